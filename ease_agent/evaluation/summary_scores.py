"""How well the keyframes summarise a stream: keyframes per ground-truth event, the share of
ground-truth events with at least one keyframe, and duplicates (a keyframe in an event that
already has one: the summary said the same thing twice)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ease_agent.evaluation.segmentation import segments


@dataclass(frozen=True)
class SummaryScore:
    per_event: float  # keyframes / ground-truth events
    coverage: float  # share of ground-truth events holding a keyframe
    duplicates: int  # keyframes beyond the first in one ground-truth event


def summary_score(keyframes: Sequence[int], truth: Sequence[int], length: int) -> SummaryScore:
    """`keyframes` are frame indices, `truth` the true boundaries of a `length`-frame stream.
    Keyframes outside the stream are an error: they cannot be attributed to an event."""
    outside = [k for k in keyframes if not 0 <= k < length]
    if outside:
        raise ValueError(f"keyframes {outside} lie outside the {length}-frame stream")
    events = segments(truth, length)
    starts = np.array([s for s, _ in events])
    counts = np.bincount(np.searchsorted(starts, np.asarray(keyframes, dtype=int), side="right") - 1,
                         minlength=len(events)) if len(keyframes) else np.zeros(len(events), int)
    return SummaryScore(len(keyframes) / len(events), float((counts > 0).mean()),
                        int(np.clip(counts - 1, 0, None).sum()))
