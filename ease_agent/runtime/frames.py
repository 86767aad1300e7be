"""What the agent does with the camera frames the bus lets through.

The bus accepts every raw encoding Foxglove names (`RAW_ENCODINGS`), so a schema-valid frame may
be grey, have an alpha channel, or be a depth image. The agent's models see RGB: colour frames are
converted (a copy only where the layout differs), depth frames are refused with a count, never
fed in and never fatal. Sequence numbers come from the sender, so a forged one must not inflate
the skipped-frame count.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from firmware_bridge.bus.messages import RawImage

#: Colour conversions to RGB; None means the pixels are already RGB.
_TO_RGB: dict[str, int | None] = {
    "rgb8": None,
    "bgr8": cv2.COLOR_BGR2RGB,
    "rgba8": cv2.COLOR_RGBA2RGB,
    "bgra8": cv2.COLOR_BGRA2RGB,
    "mono8": cv2.COLOR_GRAY2RGB,
}
#: A gap in sequence numbers longer than this (about a minute at 30 fps) is not frames lost on
#: the way but a sender that restarted, or a forged number: it is counted as a restart.
MAX_PLAUSIBLE_GAP = 2000


class UnusableFrame(ValueError):
    """A valid frame the agent's models cannot take (a depth image)."""


def frame_to_rgb(frame: RawImage) -> np.ndarray:
    """The frame's pixels as H x W x 3 uint8 RGB, or UnusableFrame."""
    if frame.encoding not in _TO_RGB:
        raise UnusableFrame(f"{frame.encoding} frames carry no colour; the agent needs "
                            f"one of {', '.join(_TO_RGB)}")
    pixels = frame.to_array()
    conversion = _TO_RGB[frame.encoding]
    return pixels if conversion is None else cv2.cvtColor(np.ascontiguousarray(pixels), conversion)


@dataclass
class SequenceCounter:
    """Frames skipped between the ones received, judged from their sequence numbers."""

    last_seq: int | None = None
    skipped: int = 0
    restarts: int = 0  # jumps backwards or beyond MAX_PLAUSIBLE_GAP

    def count(self, seq: int) -> None:
        if self.last_seq is not None:
            gap = seq - self.last_seq - 1
            if 0 < gap <= MAX_PLAUSIBLE_GAP:
                self.skipped += gap
            elif gap < -1 or gap > MAX_PLAUSIBLE_GAP:  # gap -1: the same frame again
                self.restarts += 1
        self.last_seq = seq
