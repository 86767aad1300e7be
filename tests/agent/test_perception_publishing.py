"""Boundaries and keyframes reach the bus, decodable, as soon as they are known."""

from __future__ import annotations

import numpy as np
import pytest

from ease_agent.perception.boundaries import DetectorConfig
from ease_agent.perception.pipeline import Perception, PerceptionConfig
from ease_agent.perception.publishing import PerceptionPublisher
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

pytestmark = pytest.mark.integration


def test_events_and_keyframes_are_published(profile, twin_frames) -> None:
    perception = Perception(PerceptionConfig(detector=DetectorConfig(window=6, lag=2, min_segment=6)))
    perception.calibrate(twin_frames[:24])
    with Node("agent", profile=profile) as agent, Node("viewer", profile=profile) as viewer:
        events = viewer.subscribe(Topic.AGENT_EVENTS)
        keyframes = viewer.subscribe(Topic.AGENT_KEYFRAMES)
        publisher = PerceptionPublisher(agent)
        emitted = []
        for index, frame in enumerate(twin_frames):
            result = perception.step(frame)
            publisher.publish(result, stamp_ns=1_000_000_000 + index)
            if result.boundary:
                emitted.append(result.boundary.frame)
        assert emitted, "the detector found no boundary in this sequence"
        got = [events.recv(timeout=10) for _ in emitted]
        kept = [keyframes.recv(timeout=10) for _ in emitted[:1]]
    assert [g.message.frame_seq for g in got] == emitted
    assert [g.message.event_index for g in got] == list(range(len(emitted)))
    assert got[0].message.frame_stamp_ns == 1_000_000_000 + emitted[0]
    keyframe = kept[0].message
    assert keyframe.event_index == 0 and keyframe.segment_end_seq == emitted[0] - 1
    assert keyframe.jpeg[:3] == b"\xff\xd8\xff" and np.isfinite(keyframe.error)
