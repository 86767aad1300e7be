"""Twin speed: simulated camera frames per second (physics for one frame + TinyRenderer render)
at 224x224 and 640x480 in the `urban` scenario, on one core, against the 30 fps camera rate.

    .venv/bin/python benchmarks/bench_twin.py [--quick]

Writes benchmarks/results/twin.json (not with --quick).
"""

from __future__ import annotations

import argparse
import os

from common import CAMERA_FPS, finish, twin_frame_rate

from sim_twin.world import WorldConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core, as the issue asks
    record: dict[str, object] = {}
    for width, height, frames in ((224, 224, 150), (640, 480, 40)):
        config = WorldConfig(scenario="urban", seed=0, width=width, height=height)
        fps = twin_frame_rate(config, frames // (5 if args.quick else 1))
        record[f"twin_{width}x{height}"] = {
            "value": fps, "baseline": CAMERA_FPS, "ratio": fps / CAMERA_FPS,
            "unit": "simulated frames per second (physics + render + ground truth), one core",
            "target": 1.0, "met": fps >= CAMERA_FPS}
    finish("twin", record, quick=args.quick)


if __name__ == "__main__":
    main()
