"""What each process loads before it does anything, before and after the layers were straightened.

For the processes a robot's computer runs (the emulated firmware, the driver runner with all four
drivers, `ease`'s parser, which every subcommand builds), a fresh interpreter imports the entry
modules of this checkout and of `--before` (a git revision, from a worktree), `--runs` times each:
the modules loaded, which heavy libraries and upper layers among them, the import time (median)
and the peak resident memory.

    python benchmarks/measure_import_footprint.py [--before ff17096] [--runs 5] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from common import figure, finish

ROOT = Path(__file__).resolve().parents[1]
WATCHED = ("pybullet", "gymnasium", "torch", "onnxruntime", "rerun", "scipy", "cv2", "sim_twin",
           "ease_agent")
DRIVERS = ("import drivers.locobot.run, drivers.locobot.base_kobuki, drivers.locobot.base_canopen, "
           "drivers.locobot.arm, drivers.locobot.camera")
PARSER = "import ease_cli.main; ease_cli.main.build_parser()"
#: The entry modules of each process, at each side (the emulator moved between packages).
PROCESSES = {
    "emulator": {"before": "import drivers.locobot.run, drivers.locobot.emulated_robot",
                 "after": "import emulators.run"},
    "drivers": {"before": DRIVERS, "after": DRIVERS},
    "ease parser": {"before": PARSER, "after": PARSER},
}
PROBE = """
import json, resource, sys, time
started = time.perf_counter()
exec({code!r})
elapsed = time.perf_counter() - started
tops = {{m.split('.')[0] for m in sys.modules}}
print(json.dumps({{"modules": len(sys.modules), "seconds": elapsed,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "loaded": sorted(t for t in {watched!r} if t in tops)}}))
"""


def probe(source: Path, code: str) -> dict[str, Any]:
    # The source tree first on the path, ahead of the editable install's finder.
    result = subprocess.run([sys.executable, "-c", PROBE.format(code=code, watched=WATCHED)],
                            cwd=source, env={**os.environ, "PYTHONPATH": str(source)},
                            capture_output=True, text=True, timeout=120)
    if result.returncode != 0:
        raise SystemExit(f"{code!r} failed in {source}: {result.stderr[-1500:]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def footprint(source: Path, code: str, runs: int) -> dict[str, Any]:
    samples = [probe(source, code) for _ in range(runs)]
    return {"modules": samples[0]["modules"], "loaded": samples[0]["loaded"],
            "import_s": round(statistics.median(s["seconds"] for s in samples), 3),
            "rss_mb": round(statistics.median(s["rss_mb"] for s in samples), 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default="ff17096",
                        help="the revision before (default: the layers' parent)")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="two runs each, nothing written")
    args = parser.parse_args()
    runs = 2 if args.quick else args.runs
    record: dict[str, Any] = {"before": args.before, "runs": runs, "processes": {}}
    with tempfile.TemporaryDirectory(prefix="import-footprint-") as scratch:
        worktree = Path(scratch) / "before-src"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(worktree), args.before],
                       check=True, capture_output=True)
        try:
            for name, code in PROCESSES.items():
                before = footprint(worktree, code["before"], runs)
                after = footprint(ROOT, code["after"], runs)
                record["processes"][name] = {"before": before, "after": after, **{
                    key: figure(after[key], before[key], unit, None, higher_is_better=False)
                    for key, unit in (("modules", "modules"), ("import_s", "s"), ("rss_mb", "MiB"))}}
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(worktree)],
                           capture_output=True)
    finish("import_footprint", record, quick=args.quick)


if __name__ == "__main__":
    main()
