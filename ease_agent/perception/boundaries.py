"""Streaming event boundaries from the prediction error.

The default detector follows the paper: H_t is the entropy of the prediction errors in a sliding
window of N frames, normalised to a distribution (p_i = L_E(i) / sum_j L_E(j)); boundaries are
its peaks. Peaks are found causally: frame t - lag is a peak when it is the largest value of the
window [t - 2 lag, t] around it, so each boundary is known `lag` frames after it happened; and no
boundary comes within `min_segment` frames of the previous one.

Two baselines from the reference, selectable for comparison: peaks of the raw error (same peak
rule), and the running-mean ratio rule (a boundary when L_E exceeds `ratio` times its running
mean).
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class DetectorConfig:
    kind: str = "entropy"  # "entropy", "raw_peaks" or "mean_ratio"
    window: int = 30  # N: frames in the entropy window (the stream's fps worked best in the paper)
    lag: int = 5  # frames of delay before a peak is confirmed
    min_segment: int = 15  # frames: half a second at 30 fps
    ratio: float = 1.5  # for "mean_ratio"
    mean_decay: float = 0.95  # for "mean_ratio": weight of the past in the running mean


@dataclass(frozen=True)
class Boundary:
    frame: int  # index of the frame where the new event starts
    score: float  # the detector's value there


def entropy(errors: collections.deque[float] | list[float]) -> float:
    total = sum(errors)
    if total <= 0:
        return 0.0
    return -sum((e / total) * math.log(e / total) for e in errors if e > 0)


class BoundaryDetector:
    def __init__(self, config: DetectorConfig | None = None) -> None:
        self.config = config or DetectorConfig()
        if self.config.kind not in ("entropy", "raw_peaks", "mean_ratio"):
            raise ValueError(f"unknown detector {self.config.kind!r}")
        self._errors: collections.deque[float] = collections.deque(maxlen=self.config.window)
        self._signal: collections.deque[tuple[int, float]] = collections.deque(maxlen=2 * self.config.lag + 1)
        self._mean: float | None = None
        self._last_boundary = 0
        self.frame = -1
        #: The detector's curve at the latest frame (H_t for the default), for logging.
        self.last_signal: float | None = None

    def signal(self, error: float) -> float:
        """The detector's curve for this frame (H_t for the default)."""
        if self.config.kind == "entropy":
            self._errors.append(error)
            return entropy(self._errors)
        return error

    def update(self, error: float, frame: int | None = None) -> Boundary | None:
        """Feed one frame's L_E; returns a boundary as soon as one is confirmed. `frame` is the
        stream's index of this frame (default: one after the previous), so boundaries are named in
        the caller's frames: the first frame of a stream has no error and is never fed."""
        self.frame = self.frame + 1 if frame is None else frame
        if self.config.kind == "mean_ratio":
            return self._mean_ratio(error)
        value = self.signal(error)
        self.last_signal = value
        if self.config.kind == "entropy" and len(self._errors) < self.config.window:
            return None  # the window is not full yet: H_t is not comparable (it only grows)
        self._signal.append((self.frame, value))
        if len(self._signal) < self._signal.maxlen:  # type: ignore[operator]
            return None
        centre_frame, centre_value = self._signal[self.config.lag]
        values = [v for _, v in self._signal]
        if centre_value < max(values) or centre_value <= min(values) or centre_value <= 0:
            return None  # not the window's largest, or a plateau (a flat signal has no peak)
        if centre_frame - self._last_boundary < self.config.min_segment:
            return None
        self._last_boundary = centre_frame
        return Boundary(centre_frame, centre_value)

    def _mean_ratio(self, error: float) -> Boundary | None:
        mean = self._mean
        decay = self.config.mean_decay
        self._mean = error if mean is None else decay * mean + (1 - decay) * error
        if mean is None or error <= self.config.ratio * mean:
            return None
        if self.frame - self._last_boundary < self.config.min_segment:
            return None
        self._last_boundary = self.frame
        return Boundary(self.frame, error / mean)


def detect(errors: list[float | None], config: DetectorConfig | None = None) -> list[Boundary]:
    """Every boundary a detector finds in a whole stream of L_E, one value per frame (None where a
    frame has no error: the first of a stream). Frame numbers are the list's indices."""
    detector = BoundaryDetector(config)
    found = (detector.update(error, frame) for frame, error in enumerate(errors) if error is not None)
    return [boundary for boundary in found if boundary is not None]
