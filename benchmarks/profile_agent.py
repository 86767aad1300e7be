"""Where the agent's time goes at frame rate: py-spy samples the agent process (or the twin's)
of an `ease sim` (the twin and the agent, optionally the recorder and Rerun log too) and this
script folds the samples into each function's share of the process's busy time (inclusive, the
most frequent first), plus each process's CPU share, so the gap to the agent target can be argued
from a profile rather than a guess.

    .venv/bin/python benchmarks/profile_agent.py [--node agent|twin] [--seconds 15] [--full] [--quick]

Needs py-spy (a dev dependency) and permission to ptrace a child (root, or
kernel.yama.ptrace_scope 0). Writes benchmarks/results/<node>_profile.json (not with --quick).
Not part of `ease bench`: a profile, not a figure against a baseline.
"""

from __future__ import annotations

import argparse
import collections
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import cpu_seconds, finish

#: Frames every Python process has under its work (start-up and thread bootstrap): left out.
BOOTSTRAP = {"<module>", "main", "_run", "_run_code", "_run_module_as_main", "Thread._bootstrap",
             "Thread._bootstrap_inner", "Thread.run", "run"}
TOP = 25


def _children(pid: int) -> dict[str, int]:
    """The `ease` subcommand each child process of `pid` runs ("agent", "twin", ...)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            args = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if int(stat[1]) == pid and b"ease_cli.main" in args:
            found[args[args.index(b"ease_cli.main") + 1].decode()] = int(entry.name)
    return found


def _wait_until_stepping(spy: str, agent: int, deadline: float) -> bool:
    """Whether the agent reached its frame loop (py-spy's dump of it shows EaseAgent.step) before
    the deadline. Its start-up (torch, the checkpoint, ONNX Runtime) takes from a few seconds to
    half a minute on a busy machine: a fixed wait sampled start-up instead of the loop in CI."""
    while time.monotonic() < deadline:
        dumped = subprocess.run([spy, "dump", "--pid", str(agent), "--nonblocking"], capture_output=True,
                                text=True)
        if "EaseAgent.step" in dumped.stdout or "step (ease_agent/runtime/agent.py" in dumped.stdout:
            return True
        time.sleep(0.5)
    return False


def fold(raw: str) -> dict[str, object]:
    """py-spy's raw (collapsed) stacks -> samples, threads' shares and the TOP frames' shares.
    A frame is named as py-spy names it, "function (file.py:line)", without the place."""
    total, threads, inclusive = 0, collections.Counter[str](), collections.Counter[str]()
    for line in raw.splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack or not count.isdigit():
            continue
        samples = int(count)
        total += samples
        frames = [frame.split(" (")[0] for frame in stack.split(";")]
        threads["main" if frames[0].startswith("_run_module_as_main") else "worker threads"] += samples
        for name in set(frames) - BOOTSTRAP:
            inclusive[name] += samples
    share = {name: round(count / max(1, total), 3) for name, count in inclusive.most_common(TOP)}
    return {"samples": total, "threads": {k: round(v / max(1, total), 3) for k, v in threads.items()},
            "inclusive_share": share}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--node", choices=["agent", "twin"], default="agent", help="the process to sample")
    parser.add_argument("--seconds", type=float, default=15.0, help="seconds of sampling (15)")
    parser.add_argument("--full", action="store_true", help="the full `ease sim`: recorder and Rerun log too")
    parser.add_argument("--quick", action="store_true", help="5 s of sampling, results not written")
    args = parser.parse_args()
    spy = shutil.which("py-spy") or str(Path(sys.executable).parent / "py-spy")
    if not Path(spy).exists():
        sys.exit("profile_agent: py-spy is not installed (pip install py-spy, or the dev extras)")
    seconds = 5.0 if args.quick else args.seconds
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "ease_cli.main", "sim", "--duration", str(seconds + 40), "--json",
                   "--out", out, *([] if args.full else ["--no-record"])]
        sim = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while "agent" not in (children := _children(sim.pid)) and time.monotonic() < deadline:
            time.sleep(0.5)
        if "agent" not in children or not _wait_until_stepping(spy, children["agent"], deadline + 60):
            sim.kill()
            sys.exit("profile_agent: the agent did not start stepping")
        time.sleep(3.0)  # past the first frames' warm-up
        children = _children(sim.pid)
        cpu_before = {name: cpu_seconds(pid) for name, pid in children.items()}
        raw = Path(out) / "samples.txt"
        spy_command = [spy, "record", "--pid", str(children[args.node]), "--duration", str(int(seconds)),
                       "--rate", "100", "--format", "raw", "--nonblocking", "--output", str(raw)]
        spied = subprocess.run(spy_command, capture_output=True, text=True)
        cpu = {name: round((cpu_seconds(pid) - cpu_before[name]) / seconds, 2)
               for name, pid in children.items()}
        if spied.returncode != 0 or not raw.is_file():
            sim.kill()
            sys.exit(f"profile_agent: py-spy failed: {spied.stderr.strip()[-500:]}")
        profile = fold(raw.read_text())
        summary, _ = sim.communicate(timeout=120)
    last = json.loads(summary.strip().splitlines()[-1]) if summary.strip() else {}
    session = {key: last.get(key) for key in ("fps", "skipped_frames", "camera_frames", "latency_ms")}
    finish(f"{args.node}_profile", {"profile": profile, "cpu_share_of_a_core": cpu, "session": session,
                             "full_session": args.full, "seconds": seconds}, quick=args.quick)


if __name__ == "__main__":
    main()
