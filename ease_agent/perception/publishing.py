"""Perception's results on the bus: each boundary on `agent/events` as soon as the detector
confirms it, each closed segment's keyframe on `agent/keyframes`."""

from __future__ import annotations

from ease_agent.perception.pipeline import PerceptionResult
from firmware_bridge.bus.messages import EventBoundary, Keyframe
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic


class PerceptionPublisher:
    def __init__(self, node: Node, detector: str = "entropy") -> None:
        self.detector = detector
        self._events = node.publisher(Topic.AGENT_EVENTS)
        self._keyframes = node.publisher(Topic.AGENT_KEYFRAMES)
        self._frame_stamps: dict[int, int] = {}
        self._segment_start = 0
        self.events = 0

    def publish(self, result: PerceptionResult, stamp_ns: int) -> None:
        """Call once per frame, with the frame's capture stamp."""
        self._frame_stamps[result.frame] = stamp_ns
        if result.boundary is not None:
            boundary = result.boundary
            self._events.publish(EventBoundary(
                event_index=self.events, frame_seq=boundary.frame,
                frame_stamp_ns=self._frame_stamps.get(boundary.frame, stamp_ns),
                segment_start_seq=self._segment_start, score=boundary.score, detector=self.detector))
            self.events += 1
            self._segment_start = boundary.frame
            # Only stamps of the open segment can still be needed.
            self._frame_stamps = {f: s for f, s in self._frame_stamps.items() if f >= boundary.frame}
        if result.keyframe is not None:
            keyframe = result.keyframe
            self._keyframes.publish(Keyframe(
                event_index=keyframe.event_index, frame_seq=keyframe.frame,
                frame_stamp_ns=keyframe.stamp_ns, segment_start_seq=keyframe.segment_start,
                segment_end_seq=keyframe.segment_end, error=keyframe.error,
                jpeg_base64=Keyframe.encode_jpeg(keyframe.jpeg)))
