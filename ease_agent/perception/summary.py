"""Private keyframe summaries: for the open segment only the lowest-error frame so far is kept
(constant memory); when the segment closes it becomes the segment's keyframe. No other frame is
kept. A boundary is confirmed `lag` frames after it happened, so a segment's candidates run up to
that confirmation; keeping the last `lag` frames aside instead would hold frames privacy forbids."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class KeyframeSummary:
    event_index: int
    frame: int
    stamp_ns: int
    segment_start: int
    segment_end: int
    error: float
    jpeg: bytes


class Summariser:
    def __init__(self, jpeg_quality: int = 85) -> None:
        self.jpeg_quality = jpeg_quality
        self.event_index = 0
        self.segment_start = 0
        self._best: tuple[float, int, int, bytes] | None = None  # error, frame, stamp, JPEG

    def observe(self, frame: int, stamp_ns: int, error: float, image: np.ndarray) -> None:
        """Keep `image` (as JPEG) only if it is the lowest-error frame of the open segment."""
        if self._best is None or error < self._best[0]:
            quality = [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality]
            ok, encoded = cv2.imencode(".jpg", image[:, :, ::-1], quality)
            if not ok:
                raise RuntimeError("JPEG encoding failed")
            self._best = (error, frame, stamp_ns, encoded.tobytes())

    def close_segment(self, boundary_frame: int) -> KeyframeSummary | None:
        """The keyframe of the segment that ends just before `boundary_frame`."""
        best, self._best = self._best, None
        start, self.segment_start = self.segment_start, boundary_frame
        if best is None:
            return None
        error, frame, stamp, jpeg = best
        summary = KeyframeSummary(self.event_index, frame, stamp, start, boundary_frame - 1, error, jpeg)
        self.event_index += 1
        return summary

    @property
    def frames_held(self) -> int:
        """Frames this summariser holds right now (at most one: the candidate keyframe)."""
        return 0 if self._best is None else 1
