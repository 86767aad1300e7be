"""Time from `ease review` to the whole session visible in a real browser, before and after.

Two twin sessions of the same scenario, seed and length: one recorded by the code of `--before`
(a git revision, run from a worktree: the agent log as it was, one chunk per logged row), one by
this checkout's (compacted, with the bus recording converted to typed entities). Each is opened
as a user would: `ease review ... --web`, the address in headless Chromium (SwiftShader's WebGL2,
`tests/support/browser.py`), at 1600 x 1000.

Before: that revision's `ease review agent.rrd --web`, opened at the address Rerun's own stderr
gives (its gRPC proxy; the address `ease review` printed showed nothing). After: this checkout's
`ease review agent.rrd` and `ease review agent.rrd session.mcap` (the conversion included).

"Visible": the moment after which the page's main thread stays idle (Chrome's TaskDuration, read
over the DevTools protocol, grows by under a tenth of the time for `--settle` s): every message
received and drawn. An HTTP source then says it has finished ("Data source ... has finished"),
though only when the page next draws (so the mouse is moved to check it, after the idle time is
taken); a gRPC proxy stream never does. The review's processes'
CPU is read from /proc over 10 s before the page opens (serving, no viewer yet) and over 10 s
after the browser is closed: what serving a file costs the robot computer while no one looks.
Times count from starting `ease review`, less those first 10 s.

    python benchmarks/measure_review_load.py [--duration 60] [--before 06e8c25] [--screenshot docs/review.png]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from common import cpu_seconds, descendants, finish

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "support"))
import browser  # noqa: E402 (the tests' own helpers, on the path just above)
from waiting import serves, wait_for  # noqa: E402

WEB_PORT, FILE_PORT = 9390, 9391


def sim(source: Path, out: Path, duration: float, scenario: str, seed: int) -> dict[str, Any]:
    """An `ease sim` session recorded by the code in `source` (this checkout or a worktree)."""
    command = [sys.executable, "-m", "ease_cli.main", "sim", "--duration", str(duration), "--scenario",
               scenario, "--seed", str(seed), "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(source)}
    result = subprocess.run(command, cwd=source, env=env, capture_output=True, text=True,
                            timeout=duration + 300)
    if result.returncode != 0:
        raise SystemExit(f"ease sim failed ({source}): {result.stderr[-2000:]}")
    return {name: (out / name).stat().st_size for name in ("agent.rrd", "session.mcap")}


def tree_cpu_seconds(root: int) -> float:
    """CPU seconds of process `root` and all its descendants (`ease review` starts the viewer in a
    process group of its own, so a group would miss it); a process gone meanwhile counts 0."""
    total = 0.0
    for pid in [root, *descendants(root)]:
        with contextlib.suppress(OSError):
            total += cpu_seconds(pid)
    return total


def cpu_over(root: int, seconds: float) -> float:
    """Cores `root`'s process tree kept busy over the next `seconds` (1.0: one whole core)."""
    before = tree_cpu_seconds(root)
    time.sleep(seconds)
    return (tree_cpu_seconds(root) - before) / seconds


def visible_after(page: browser.ViewerPage, settle: float, timeout: float) -> float | None:
    """Seconds from opening the page to the start of the first `settle`-long stretch in which the
    page's main thread was busy for under a tenth of the time."""
    cdp = page.page.context.new_cdp_session(page.page)
    cdp.send("Performance.enable")
    samples: list[tuple[float, float]] = []  # (seconds since opening, TaskDuration)
    while time.monotonic() - page.opened_at < timeout:
        metrics = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
        now = time.monotonic() - page.opened_at
        samples.append((now, metrics["TaskDuration"]))
        for start, busy in samples:
            if now - start >= settle:
                if metrics["TaskDuration"] - busy < 0.1 * (now - start) and start > 2.0:
                    return start
            else:
                break
        samples = [s for s in samples if now - s[0] <= settle + 1.0]
        page.page.wait_for_timeout(500)
    return None


def measure(name: str, command: list[str], cwd: Path, env: dict[str, str], sources: int, settle: float,
            screenshot: Path | None) -> dict[str, Any]:
    started = time.monotonic()
    review = subprocess.Popen(command, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                              text=True, start_new_session=True)
    try:
        if sources:  # this checkout's `ease review`: its first line has the address
            line = review.stdout.readline() if review.stdout else ""
            found = re.search(r"open (http://\S+) in a browser", line)
            if not found:
                raise SystemExit(f"{name}: no address in {line!r}")
            address = found.group(1)
        else:  # before: the gRPC proxy's address, as Rerun's stderr gave it
            address = (f"http://127.0.0.1:{WEB_PORT}?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{FILE_PORT}"
                       "%2Fproxy")
            if not wait_for(lambda: serves(f"http://127.0.0.1:{WEB_PORT}/"), timeout=120, poll=0.2):
                raise SystemExit(f"nothing served at http://127.0.0.1:{WEB_PORT}/")
        ready = time.monotonic() - started
        waiting_cpu = cpu_over(review.pid, 10.0)  # serving, no viewer yet
        opened = time.monotonic() - started
        with browser.viewer_page(address) as page:
            visible = visible_after(page, settle, timeout=900)
            # Then: had the HTTP sources really finished (the page idle because loaded, not
            # stalled)? They say so on the next redraw, which the mouse now causes.
            finished = page.wait_loaded(sources, (visible or 0) + 30) is not None if sources else None
            if screenshot is not None:
                page.screenshot(screenshot)
            refused = sorted(page.refused)
        idle_cpu = cpu_over(review.pid, 10.0)  # the viewer closed
    finally:
        os.killpg(review.pid, signal.SIGINT)
        try:
            review.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(review.pid, signal.SIGKILL)
    # Seconds from starting `ease review`, less the 10 s it served with no page open.
    record = {"ready_s": round(ready, 1),
              "visible_s": None if visible is None else round(opened - 10.0 + visible, 1),
              "sources_finished_when_idle": finished,
              "server_cpu_no_viewer_yet": round(waiting_cpu, 3),
              "server_cpu_viewer_closed": round(idle_cpu, 3),
              "refused_hosts": refused}
    print(name, record, flush=True)
    return record


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--scenario", default="room")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--before", default="06e8c25", help="the git revision measured as before")
    parser.add_argument("--settle", type=float, default=5.0, help="idle seconds that count as loaded")
    parser.add_argument("--screenshot", type=Path, help="save the after view (agent log and MCAP) here")
    parser.add_argument("--quick", action="store_true", help="a 15-s session, nothing written")
    args = parser.parse_args()
    if (reason := browser.missing()) is not None:
        raise SystemExit(reason)
    duration = 15.0 if args.quick else args.duration
    with tempfile.TemporaryDirectory(prefix="review-load-") as scratch:
        tmp = Path(scratch)
        worktree = tmp / "before-src"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(worktree), args.before],
                       check=True, capture_output=True)
        try:
            sizes = {"before": sim(worktree, tmp / "before", duration, args.scenario, args.seed),
                     "after": sim(ROOT, tmp / "after", duration, args.scenario, args.seed)}
            ease = [sys.executable, "-m", "ease_cli.main", "review"]
            ports = ["--web", "--web-port", str(WEB_PORT)]
            before_env = {**os.environ, "PYTHONPATH": str(worktree)}
            after_log, after_mcap = str(tmp / "after" / "agent.rrd"), str(tmp / "after" / "session.mcap")
            files = ["--file-port", str(FILE_PORT)]
            runs = {
                "before": measure("before", [*ease, str(tmp / "before" / "agent.rrd"), *ports, "--grpc-port",
                                             str(FILE_PORT)], worktree, before_env, 0, args.settle, None),
                "after_agent_log": measure("after_agent_log", [*ease, after_log, *ports, *files],
                                           ROOT, dict(os.environ), 1, args.settle, None),
                "after_with_mcap": measure("after_with_mcap", [*ease, after_log, after_mcap, *ports, *files],
                                           ROOT, dict(os.environ), 2, args.settle, args.screenshot),
            }
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(worktree)],
                           capture_output=True)
    before = runs["before"]["visible_s"]
    ratios = {name: round(before / run["visible_s"], 2) if before and run["visible_s"] else None
              for name, run in runs.items() if name != "before"}
    finish("review_load", {"duration_s": duration, "scenario": args.scenario, "seed": args.seed,
                           "before_revision": args.before, "file_bytes": sizes, "settle_s": args.settle,
                           "runs": runs, "before_over_after": ratios}, quick=args.quick,
           browser=subprocess.run([browser.chromium() or "chromium", "--version"], capture_output=True,
                                  text=True).stdout.strip())


if __name__ == "__main__":
    main()
