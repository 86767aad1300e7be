"""How much the focus steering's distance reading is worth, and how well the focus row reads it.

1. The bound, on the truth (no camera, fast): the PID oracle with the exact distance, with none
   (it only turns, as the focus PID did before it read the row), and with a three-level one
   ("nearer than 2.2 m", "about right", "beyond 3 m": what a coarse row can say), in 60-s
   sessions on tuning seeds (30 on, outside the headline table's 0-19).
2. The reading: the shipped `ease` checkpoint's perception on frames of a robot driven on the
   truth at a distance that swings between 1.3 and 4 m; the rank correlation between the error
   map's argmax row (and alpha's row centroid) and the true distance, the median distance per
   argmax row, and what `distance_of` reads from each row; beside it a candidate cue, how many
   rows the error blob around the peak spans (`blob_extent`).

    .venv/bin/python benchmarks/measure_focus_distance.py [--quick]

Writes benchmarks/results/focus_distance.json (not with --quick).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from pathlib import Path
from typing import Any

import numpy as np
from common import finish
from scipy.stats import spearmanr

from ease_agent import checkpoint
from ease_agent.control.steering import (
    ATTENDED_HEIGHT_M,
    EXPECTED_DISTANCE_M,
    Steering,
    distance_of,
    focal_px,
)
from ease_agent.evaluation.baselines import OraclePid
from ease_agent.evaluation.episodes import run_episode
from ease_agent.shipped import shipped
from robot_core.description import D435_HEIGHT_M
from sim_twin.env import EaseTrackEnv

RESULTS = Path(__file__).parent / "results" / "focus_distance.json"
SESSION_FRAMES = 1800
SIZE = 224


class _BearingOnly(OraclePid):
    name = "oracle_bearing_only"

    def act(self, frame: np.ndarray, info: dict[str, Any]) -> int:
        return self.steer(float(info["bearing"]), EXPECTED_DISTANCE_M, bool(info.get("bumper")))


class _ThreeLevels(OraclePid):
    name = "oracle_three_levels"

    def act(self, frame: np.ndarray, info: dict[str, Any]) -> int:
        distance = float(info["distance"])
        level = 2.0 if distance < 2.2 else 3.3 if distance > 3.0 else EXPECTED_DISTANCE_M
        return self.steer(float(info["bearing"]), level, bool(info.get("bumper")))


def bound(scenario: str, seeds: list[int]) -> dict[str, dict[str, float]]:
    env = EaseTrackEnv(scenario, max_steps=SESSION_FRAMES, observe=False)
    try:
        cells = {}
        for policy in (OraclePid(), _BearingOnly(), _ThreeLevels()):
            traces = [run_episode(policy, env, seed) for seed in seeds]
            cells[policy.name] = {"AR": statistics.mean(t.score.reward for t in traces),
                                  "kept": sum(not t.score.lost for t in traces), "sessions": len(traces)}
        return cells
    finally:
        env.close()


def attended_height(y: float, distance: float) -> float:
    """How high above the floor the focus point sits, from its row and the true distance: the
    inverse of `distance_of` (what ATTENDED_HEIGHT_M assumes)."""
    return D435_HEIGHT_M + distance * (SIZE / 2 - y) / focal_px(SIZE)


def blob_extent(cell_error: np.ndarray, cell: tuple[int, int], share: float = 0.3) -> int:
    """How many rows the error blob around the peak spans: from the peak cell up and down, the
    rows whose largest error within a column of the peak's is at least `share` of the peak's,
    contiguous. A candidate distance cue: a person near the camera fills more rows."""
    row, col = cell
    band = cell_error[:, max(col - 1, 0):col + 2].max(axis=1)
    threshold = share * cell_error[row, col]
    top = bottom = row
    while top > 0 and band[top - 1] >= threshold:
        top -= 1
    while bottom < len(band) - 1 and band[bottom + 1] >= threshold:
        bottom += 1
    return bottom - top + 1


def reading(seeds: list[int], frames: int) -> dict[str, Any]:
    model = checkpoint.load(shipped("ease"), threads=1, backend="onnxruntime")
    steering = Steering(primitives=model.primitives.primitives())
    env = EaseTrackEnv("room", max_steps=frames)
    rows, centroids, distances, heights, extents = [], [], [], [], []
    grid = 7
    try:
        for seed in seeds:
            frame, info = env.reset(seed=seed)
            model.perception.reset()
            steering.reset()
            for step in range(frames):
                result = model.perception.step(frame, step)
                if result.attention is not None and info["in_view"]:
                    alpha = result.attention.alpha.numpy()
                    grid = alpha.shape[0]
                    rows.append(result.attention.cell[0])
                    heights.append(attended_height((result.attention.cell[0] + 0.5) * SIZE / grid,
                                                   float(info["distance"])))
                    centroids.append(float((alpha.sum(1) * (np.arange(alpha.shape[0]) + 0.5)).sum()))
                    distances.append(float(info["distance"]))
                    assert result.cell_error is not None
                    extents.append(blob_extent(result.cell_error.numpy(), result.attention.cell))
                # The PID believes the person nearer or farther than they are, so the robot
                # keeps them at a distance that swings between 1.3 and 4 m.
                wanted = 2.65 + 1.35 * math.sin(2 * math.pi * step / 400)
                believed = float(info["distance"]) * EXPECTED_DISTANCE_M / wanted
                action = steering.steer(float(info["bearing"]), believed, bool(info.get("bumper")))
                frame, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
    finally:
        env.close()
    by_row = {}
    for row in sorted(set(rows)):
        chosen = [d for r, d in zip(rows, distances, strict=True) if r == row]
        by_row[str(row)] = {"frames": len(chosen), "median_true_m": statistics.median(chosen),
                            "distance_of_m": distance_of((row + 0.5) * SIZE / grid, SIZE, SIZE)}
    by_extent = {str(k): {"frames": extents.count(k), "median_true_m": statistics.median(
        [d for e, d in zip(extents, distances, strict=True) if e == k])} for k in sorted(set(extents))}
    quartiles = [float(q) for q in np.percentile(heights, [25, 50, 75])]
    return {"frames": len(distances), "true_range_m": [min(distances), max(distances)], "grid": grid,
            "attended_height_m": {"p25": quartiles[0], "median": quartiles[1], "p75": quartiles[2],
                                  "assumed": ATTENDED_HEIGHT_M},
            "spearman_argmax_row": float(spearmanr(rows, distances).correlation),
            "spearman_alpha_row_centroid": float(spearmanr(centroids, distances).correlation),
            "spearman_blob_extent": float(spearmanr(extents, distances).correlation),
            "by_blob_extent": by_extent,
            "by_argmax_row": by_row}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="two seeds, short episodes; writes nothing")
    parser.add_argument("--reading-only", action="store_true",
                        help="only part 2 (for a new checkpoint: the bound reads no perception); "
                             "keeps the bound of the results file")
    args = parser.parse_args()
    seeds = list(range(30, 32 if args.quick else 40))
    if args.reading_only:
        bounds = json.loads(RESULTS.read_text())["bound"]
    else:
        bounds = {scenario: bound(scenario, seeds) for scenario in ("room", "hard")}
    record = {"bound": bounds,
              "reading": reading([30, 31] if args.quick else [30, 31, 32], 100 if args.quick else 500)}
    finish("focus_distance", record, quick=args.quick)


if __name__ == "__main__":
    main()
