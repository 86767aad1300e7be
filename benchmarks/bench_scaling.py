"""How cost grows: the agent's perception step (encoder in ONNX Runtime as the agent runs it,
LSTM-Event over the grid, attention, boundaries; one thread, as `ease sim` runs it) at 160, 224
and 320 pixel inputs against 224, and the twin's frame rate (physics + render + ground truth,
224 x 224, one core) with 1, 2 and 4 people in the room against 1. The Q-network reads a 7 x 7
grid, so it runs at 224 only: it is not in these figures (it costs about 1 ms).

    .venv/bin/python benchmarks/bench_scaling.py [--quick]

Writes benchmarks/results/scaling.json (not with --quick).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch
from common import figure, finish, twin_frame_rate, twin_frames

from ease_agent.perception.encoder import EncoderConfig
from ease_agent.perception.pipeline import Perception, PerceptionConfig
from sim_twin.world import WorldConfig

SIZES = (160, 224, 320)
PEOPLE = (1, 2, 4)


def perception_ms(size: int, count: int) -> tuple[float, float]:
    images = twin_frames(count, seed=3, size=size)
    perception = Perception(PerceptionConfig(encoder=EncoderConfig(input_size=size, backend="onnxruntime")))
    perception.calibrate(images[:16])
    for image in images[:5]:
        perception.step(image)  # warm up
    times = []
    for image in images:
        started = time.perf_counter()
        perception.step(image)
        times.append((time.perf_counter() - started) * 1e3)
    return float(np.median(times)), float(np.percentile(times, 99))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    count = 20 if args.quick else 100
    torch.set_num_threads(1)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core for both, as they run
    step = {size: perception_ms(size, count) for size in SIZES}
    fps = {people: twin_frame_rate(WorldConfig(scenario="room", seed=0, distractors=people - 1), count)
           for people in PEOPLE}
    record: dict[str, object] = {}
    for size in SIZES:
        record[f"perception_{size}px"] = figure(
            step[size][0], step[224][0], f"ms per perception step at {size} x {size}, median (baseline: 224)",
            None, higher_is_better=False, p99_ms=step[size][1], pixels_ratio=(size / 224) ** 2)
    for people in PEOPLE:
        record[f"twin_{people}_people"] = figure(
            fps[people], fps[1], f"twin frames/s with {people} people, 224 x 224 (baseline: 1 person)",
            None, higher_is_better=True)
    finish("scaling", record, quick=args.quick, torch=torch.__version__)


if __name__ == "__main__":
    main()
