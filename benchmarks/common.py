"""What every benchmark records beside its figures: the machine, the date and the command."""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

from firmware_bridge.bus.topics import CAMERA_FPS

RESULTS = Path(__file__).parent / "results"


def cpu_seconds(pid: int) -> float:
    """User and system CPU seconds process `pid` has used (OSError once it is gone)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def descendants(pid: int) -> list[int]:
    """Every process below `pid` (children, their children, ...)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                parent = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(parent, []).append(int(entry.name))
    found, stack = [], [pid]
    while stack:
        for child in children.get(stack.pop(), []):
            found.append(child)
            stack.append(child)
    return found


def twin_frames(count: int, scenario: str = "room", seed: int = 0, size: int = 224) -> list[Any]:
    """`count` consecutive camera frames of a seeded twin episode (the robot still)."""
    from sim_twin.world import TwinWorld, WorldConfig  # only the benchmarks that render pay for it

    world = TwinWorld(WorldConfig(scenario=scenario, seed=seed, width=size, height=size))
    frames = []
    for _ in range(count):
        world.step(1 / CAMERA_FPS)
        frames.append(world.render())
    world.close()
    return frames


def twin_frame_rate(config: Any, frames: int) -> float:
    """Simulated camera frames per second (physics for a frame, render, ground truth) of a twin
    built from `config` (a WorldConfig), after one warm-up frame."""
    from sim_twin.world import TwinWorld

    world = TwinWorld(config)
    try:
        world.step(1 / CAMERA_FPS)
        world.render()
        started = time.perf_counter()
        for _ in range(frames):
            world.step(1 / CAMERA_FPS)
            world.render()
            world.truth()
        return frames / (time.perf_counter() - started)
    finally:
        world.close()


#: Where `ease bench` asks for a copy of the record (quick runs included): the file it reads back
#: (ease_cli/bench_suite.py uses the same name).
COPY_ENV = "EASE_BENCH_RECORD"


def figure(value: float, baseline: float, unit: str, target: float | None, *, higher_is_better: bool,
           **details: Any) -> dict[str, Any]:
    """One headline figure in the suite's shape: value, baseline, ratio (value / baseline), unit,
    target (for the ratio) and whether it is met; `details` ride along."""
    ratio = value / baseline if baseline else float("nan")
    met = None if target is None else (ratio >= target if higher_is_better else ratio <= target)
    return {"value": value, "baseline": baseline, "ratio": ratio, "unit": unit, "target": target, "met": met,
            **details}


def finish(name: str, record: dict[str, Any], *, quick: bool, **machine: str) -> None:
    """Print the record and, unless it was a quick run, write `results/<name>.json`."""
    record["machine"] = {"cpus": os.cpu_count(), "python": platform.python_version(), **machine}
    record["date"] = time.strftime("%Y-%m-%d")
    record["command"] = " ".join([f"python benchmarks/{Path(sys.argv[0]).name}", *sys.argv[1:]])
    text = json.dumps(record, indent=2) + "\n"
    print(text, end="")
    if not quick:
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / f"{name}.json").write_text(text)
    if copy := os.environ.get(COPY_ENV):
        Path(copy).write_text(text)
