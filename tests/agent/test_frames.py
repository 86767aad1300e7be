"""The agent's frame intake: colour encodings become the same RGB pixels, depth is refused,
and the skipped-frame count trusts only plausible sequence gaps."""

from __future__ import annotations

import numpy as np
import pytest

from ease_agent.runtime.frames import MAX_PLAUSIBLE_GAP, SequenceCounter, UnusableFrame, frame_to_rgb
from firmware_bridge.bus.messages import RawImage

RGB = np.random.default_rng(0).integers(0, 256, (4, 5, 3), dtype=np.uint8)


def _padded(array: np.ndarray, encoding: str, padding: int = 3) -> RawImage:
    """The frame a camera with row padding would send (step longer than a row)."""
    packed = RawImage.from_array(array, encoding)
    rows = np.frombuffer(packed.data, dtype=np.uint8).reshape(packed.height, -1)
    padded = np.concatenate([rows, np.full((packed.height, padding), 7, dtype=np.uint8)], axis=1)
    return RawImage(width=packed.width, height=packed.height, encoding=encoding,
                    step=packed.step + padding, data=padded.tobytes())


@pytest.mark.parametrize("encoding, pixels", [
    ("rgb8", RGB),
    ("bgr8", RGB[..., ::-1]),
    ("rgba8", np.dstack([RGB, np.full(RGB.shape[:2], 200, dtype=np.uint8)])),
    ("bgra8", np.dstack([RGB[..., ::-1], np.full(RGB.shape[:2], 200, dtype=np.uint8)])),
])
def test_colour_frames_become_the_same_rgb_pixels(encoding: str, pixels: np.ndarray) -> None:
    assert np.array_equal(frame_to_rgb(_padded(np.ascontiguousarray(pixels), encoding)), RGB)


def test_a_grey_frame_becomes_three_equal_channels() -> None:
    grey = RGB[..., 0].copy()
    rgb = frame_to_rgb(_padded(grey, "mono8"))
    assert rgb.shape == (4, 5, 3) and all(np.array_equal(rgb[..., c], grey) for c in range(3))


@pytest.mark.parametrize("encoding, dtype", [("32FC1", "<f4"), ("mono16", "<u2"), ("16UC1", "<u2")])
def test_depth_frames_are_refused_by_name(encoding: str, dtype: str) -> None:
    with pytest.raises(UnusableFrame, match=encoding):
        frame_to_rgb(RawImage.from_array(np.ones((2, 2), dtype=dtype), encoding))


def test_plausible_gaps_are_skipped_frames_forged_ones_are_restarts() -> None:
    counter = SequenceCounter()
    for seq in (0, 1, 4, 4, 10):  # 2 lost, a repeat, 5 lost
        counter.count(seq)
    assert (counter.skipped, counter.restarts) == (7, 0)
    for seq in (2**62, 3, 3 + MAX_PLAUSIBLE_GAP + 2):
        counter.count(seq)
    assert (counter.skipped, counter.restarts) == (7, 3)
    counter.count(3 + MAX_PLAUSIBLE_GAP + 2 + MAX_PLAUSIBLE_GAP + 1)  # the largest plausible gap
    assert (counter.skipped, counter.restarts) == (7 + MAX_PLAUSIBLE_GAP, 3)
