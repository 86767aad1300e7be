"""The camera's depth in the review (`ease review`'s conversion, `review/bus_log.py`): each
`camera/depth` frame of a recording becomes a lossless 16-bit PNG of millimetres in Rerun, in its
own view beside the colour; a depth topic carrying colour is counted as undecodable and loses
nothing else; the file reads back in Rerun with the depth entity."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from ease_agent.review import layout
from ease_agent.review.bus_log import convert, depth_png
from firmware_bridge.bus.messages import Header, RawImage, VelocityCommand
from firmware_bridge.bus.topics import Topic, spec
from firmware_bridge.record.mcap_file import McapFile
from tests.support.rrd import printed, verified


def a_depth_scene() -> np.ndarray:
    """Metres: a wall 4.2 m away, a person 2.5 m away, a hole (no reading) and the far plane."""
    metres = np.full((48, 64), 4.2, np.float32)
    metres[10:40, 20:30] = 2.5
    metres[0:5, 0:5] = 0.0
    metres[45:, 50:] = 80.0  # beyond the 16-bit range: clipped to 65.535 m
    return metres


def test_a_depth_frame_becomes_a_lossless_png_of_millimetres() -> None:
    metres = a_depth_scene()
    for message in (RawImage.from_depth(metres), RawImage.from_array(metres, encoding="32FC1")):
        decoded = cv2.imdecode(np.frombuffer(depth_png(message), np.uint8), cv2.IMREAD_UNCHANGED)
        assert decoded.dtype == np.uint16 and decoded.shape == metres.shape
        assert (decoded == RawImage.from_depth(metres).to_array()).all()  # every millimetre kept
        assert decoded[20, 25] == 2500 and decoded[0, 0] == 0 and decoded[47, 63] == 65535
    with pytest.raises(ValueError, match="not a depth encoding"):
        depth_png(RawImage.from_array(np.zeros((4, 4, 3), np.uint8), encoding="rgb8"))


def test_a_recordings_depth_is_reviewed_in_its_own_view(tmp_path: Path) -> None:
    depth, command = spec(Topic.CAMERA_DEPTH), spec(Topic.BASE_CMD_VEL)
    recording = McapFile(tmp_path / "session.mcap", {"test": "review depth"})
    metres = a_depth_scene()
    for seq in range(5):
        stamp = (seq + 1) * 33_000_000
        frame = RawImage.from_depth(metres + 0.01 * seq, header=Header(stamp_ns=stamp, seq=seq))
        recording.write(depth, depth.key(), depth.encode(frame), stamp, stamp, seq)
        moved = VelocityCommand(header=Header(stamp_ns=stamp, seq=seq), linear_x=0.1, angular_z=0.0)
        recording.write(command, command.key(), command.encode(moved), stamp, stamp, seq)
    colour = RawImage.from_array(np.zeros((48, 64, 3), np.uint8), encoding="rgb8", header=Header(seq=5))
    recording.write(depth, depth.key(), depth.encode(colour), 6 * 33_000_000, 6 * 33_000_000, 5)
    recording.finish()

    rrd = tmp_path / "session.rrd"
    conversion = convert(tmp_path / "session.mcap", rrd)
    assert conversion.logged["camera/depth"] == 5 and conversion.undecodable["camera/depth"] == 1
    assert conversion.logged["base/cmd_vel"] == 5  # the bad frame lost nothing else
    assert verified(rrd)
    text = printed(rrd)
    assert layout.CAMERA_DEPTH in text and "EncodedDepthImage" in text
    assert not layout.CAMERA_DEPTH.startswith(f"{layout.CAMERA}/")  # not drawn over the colour view
