"""What the agent hands its review log for each frame (kept apart from the log itself, so the
agent can build one without importing Rerun when no log is kept)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ease_agent.perception.pipeline import PerceptionResult


@dataclass(frozen=True)
class ReviewSample:
    """One processed frame, as the review log takes it."""

    result: PerceptionResult
    image: np.ndarray  # the RGB frame the agent saw
    stamp_ns: int  # the frame's bus stamp: the shared timeline
    entropy: float | None  # H_t, once the detector's window has filled
    action: str = ""  # the motion primitive chosen
    action_index: int | None = None
    linear: float | None = None  # the velocity sent to the base, after the command filter
    angular: float | None = None
