"""The agent's depth frames over real Zenoh on loopback: each colour frame takes the depth of its
own stamp, waits a little for one not yet there, goes on without one that does not come, and
refuses one that cannot be its depth."""

from __future__ import annotations

import logging
import time

import numpy as np
import pytest
from samples import depth_ramp

from ease_agent.runtime.depth_frames import DepthFrames
from firmware_bridge.bus.messages import Header, RawImage
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

HEIGHT, WIDTH = 48, 64


def colour(stamp_ns: int, height: int = HEIGHT, width: int = WIDTH) -> RawImage:
    return RawImage.from_array(np.zeros((height, width, 3), dtype=np.uint8),
                               header=Header(stamp_ns=stamp_ns, seq=stamp_ns))


def depth(stamp_ns: int, metres: float, height: int = HEIGHT, width: int = WIDTH) -> RawImage:
    return RawImage.from_depth(np.full((height, width), metres, dtype=np.float32),
                               header=Header(stamp_ns=stamp_ns, seq=stamp_ns))


@pytest.mark.timeout(60)
def test_each_colour_frame_takes_the_depth_of_its_own_stamp(profile, caplog) -> None:
    with Node("depth_test", profile=profile, announce=False) as node:
        out = node.publisher(Topic.CAMERA_DEPTH)
        frames = DepthFrames(node.subscribe(Topic.CAMERA_DEPTH, capacity=8), wait_s=2.0, recent_s=30.0)
        # A camera whose depth has not come (one without depth): no wait at all.
        started = time.monotonic()
        assert frames.for_frame(colour(50)) is None
        assert time.monotonic() - started < 1.0  # (bounds far from the 2-s wait: a loaded machine)
        for stamp in (100, 200, 300):  # three depth frames before the colour frames come
            out.publish(depth(stamp, stamp / 100), keep_header=True)
        time.sleep(0.5)
        # The second frame's depth, not the newest one: they pair by stamp.
        second = frames.for_frame(colour(200))
        assert second is not None and float(second[0, 0]) == pytest.approx(2.0)
        # An older frame's depth is still there after a newer one was taken (a frame taken late).
        assert float(frames.for_frame(colour(100))[0, 0]) == pytest.approx(1.0)

        # A depth published just after its colour frame is waited for (within `wait_s`).
        started = time.monotonic()
        out.publish(depth(400, 4.0), keep_header=True)
        late = frames.for_frame(colour(400))
        assert late is not None and float(late[0, 0]) == pytest.approx(4.0)
        assert time.monotonic() - started < 1.5  # as soon as it came, not the whole wait

        # A frame whose depth never comes: not waited for once a newer depth is there...
        out.publish(depth(600, 6.0), keep_header=True)
        time.sleep(0.3)
        started = time.monotonic()
        assert frames.for_frame(colour(500)) is None
        assert time.monotonic() - started < 1.0
        # ... and otherwise waited for no longer than `wait_s`.
        started = time.monotonic()
        assert frames.for_frame(colour(700)) is None
        assert 1.95 <= time.monotonic() - started < 10.0
        assert frames.counters.unpaired == 3

        # A depth of another size than its colour frame, or not depth at all, is refused.
        with caplog.at_level(logging.WARNING):
            out.publish(depth(800, 1.0, HEIGHT // 2, WIDTH // 2), keep_header=True)
            assert frames.for_frame(colour(800)) is None
            out.publish(colour(900), keep_header=True)  # colour on the depth topic
            assert frames.for_frame(colour(900)) is None
        assert frames.counters.refused == 2
        assert "must be aligned" in caplog.text and "not a depth encoding" in caplog.text
        assert frames.counters.paired == 3


@pytest.mark.timeout(60)
def test_the_depth_comes_back_as_the_twin_gave_it(profile) -> None:
    """Millimetres on the bus, metres to the controller: the ramp's readings within half a mm."""
    ramp = depth_ramp(HEIGHT, WIDTH)
    with Node("depth_test", profile=profile, announce=False) as node:
        out = node.publisher(Topic.CAMERA_DEPTH)
        frames = DepthFrames(node.subscribe(Topic.CAMERA_DEPTH, capacity=8), wait_s=0.005)
        out.publish(RawImage.from_depth(ramp, header=Header(stamp_ns=7, seq=7)), keep_header=True)
        time.sleep(0.5)  # the first depth is not waited for: until one came, the camera has none
        back = frames.for_frame(colour(7))
    assert back is not None and back.shape == ramp.shape
    assert np.abs(back - ramp).max() <= 0.0005 + 1e-6 and back[0, 0] == 0.0
