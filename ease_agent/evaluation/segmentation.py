"""Frame-level segmentation scores (Aakur & Sarkar 2019): the frames between consecutive
boundaries form segments, predicted segments are matched to ground-truth segments, and each
ground-truth segment scores the IoU of the predicted segment matched to it (0 when none is).

Two matchings, because the literature uses both and they differ a lot on over-segmentation:

- `positional`: the k-th predicted segment is matched to the k-th ground-truth segment (what the
  original code did). One spurious early boundary shifts every later pairing.
- `hungarian`: the one-to-one assignment that maximises the total overlap in frames
  (scipy's linear_sum_assignment).

Accuracy is the share of frames that lie in both a ground-truth segment and the predicted
segment matched to it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

MATCHINGS = ("positional", "hungarian")


@dataclass(frozen=True)
class SegmentationScore:
    iou: float  # mean over ground-truth segments
    accuracy: float  # share of frames
    matching: str


def segments(boundaries: Sequence[int], length: int) -> list[tuple[int, int]]:
    """[start, end) of each segment of a `length`-frame stream; a boundary is the first frame of a
    new segment, so boundaries at frame 0 or at or past the end start nothing."""
    if length <= 0:
        raise ValueError("a segmentation needs at least one frame")
    cuts = sorted({b for b in boundaries if 0 < b < length})
    starts = [0, *cuts]
    return list(zip(starts, [*cuts, length], strict=True))


def _overlaps(predicted: list[tuple[int, int]], truth: list[tuple[int, int]]) -> np.ndarray:
    """Frames shared by each (ground-truth, predicted) pair."""
    t_start, t_end = (np.array(x)[:, None] for x in zip(*truth, strict=True))
    p_start, p_end = (np.array(x)[None, :] for x in zip(*predicted, strict=True))
    return np.clip(np.minimum(t_end, p_end) - np.maximum(t_start, p_start), 0, None)


def score(predicted: Sequence[int], truth: Sequence[int], length: int,
          matching: str = "hungarian") -> SegmentationScore:
    """IoU and accuracy of the predicted boundaries against the true ones over `length` frames."""
    if matching not in MATCHINGS:
        raise ValueError(f"matching is one of {', '.join(MATCHINGS)}, not {matching!r}")
    pred, true = segments(predicted, length), segments(truth, length)
    overlap = _overlaps(pred, true)
    true_len = np.array([e - s for s, e in true])[:, None]
    pred_len = np.array([e - s for s, e in pred])[None, :]
    iou = overlap / (true_len + pred_len - overlap)
    if matching == "positional":
        rows = cols = np.arange(min(len(true), len(pred)))
    else:
        rows, cols = linear_sum_assignment(overlap, maximize=True)
    return SegmentationScore(float(iou[rows, cols].sum() / len(true)),
                             float(overlap[rows, cols].sum() / length), matching)
