"""Event-boundary precision, recall and F1 with a frame tolerance, matched as in the Generic
Event Boundary Detection evaluation: each ground-truth boundary, in order, takes the nearest
unused predicted boundary, and it is a hit if that one is within the tolerance. One-to-one,
greedy. The paper reports tolerances of 2 to 15 frames (strict) and 15 to 45 (relaxed) at 30 fps."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass

STRICT = range(2, 16)
RELAXED = range(15, 46)


@dataclass(frozen=True)
class BoundaryScore:
    precision: float
    recall: float
    f1: float
    hits: int


def match(predicted: Sequence[int], truth: Sequence[int], tolerance: int) -> BoundaryScore:
    if tolerance < 0:
        raise ValueError("the tolerance is a number of frames, at least 0")
    unused = sorted(predicted)
    hits = 0
    for boundary in sorted(truth):
        if not unused:
            break
        nearest = min(range(len(unused)), key=lambda i: abs(unused[i] - boundary))
        if abs(unused[nearest] - boundary) <= tolerance:
            hits += 1
            unused.pop(nearest)
    precision = hits / len(predicted) if predicted else 0.0
    recall = hits / len(truth) if truth else 0.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return BoundaryScore(precision, recall, f1, hits)


def mean_over(predicted: Sequence[int], truth: Sequence[int], tolerances: range) -> BoundaryScore:
    """The mean of precision, recall and F1 across a range of tolerances."""
    scores = [match(predicted, truth, t) for t in tolerances]
    mean = statistics.fmean
    return BoundaryScore(mean(s.precision for s in scores), mean(s.recall for s in scores),
                         mean(s.f1 for s in scores), round(mean(s.hits for s in scores)))
