"""Perception's results on the bus: each boundary on `agent/events` as soon as the detector
confirms it, each closed segment's keyframe on `agent/keyframes`.

Perception counts the frames it processed; the bus speaks in camera sequence numbers (a live
agent skips frames when it falls behind), so the publisher maps one to the other for the frames
of the open segment, the only ones a later message can still name."""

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
        self._frames: dict[int, tuple[int, int]] = {}  # processed frame -> (stamp, camera seq)
        self._segment_start = 0
        self.events = 0
        self.keyframes = 0

    def _seq(self, frame: int) -> int:
        return self._frames.get(frame, (0, frame))[1]

    def publish(self, result: PerceptionResult, stamp_ns: int, seq: int | None = None) -> None:
        """Call once per processed frame, with the frame's capture stamp and camera sequence
        number (None: the same as perception's frame count, as for a recorded video)."""
        self._frames[result.frame] = (stamp_ns, result.frame if seq is None else seq)
        if result.boundary is not None:
            boundary = result.boundary
            self._events.publish(EventBoundary(
                event_index=self.events, frame_seq=self._seq(boundary.frame),
                frame_stamp_ns=self._frames.get(boundary.frame, (stamp_ns, 0))[0],
                segment_start_seq=self._seq(self._segment_start), score=boundary.score,
                detector=self.detector))
            self.events += 1
        if result.keyframe is not None:
            keyframe = result.keyframe
            self._keyframes.publish(Keyframe(
                event_index=keyframe.event_index, frame_seq=self._seq(keyframe.frame),
                frame_stamp_ns=keyframe.stamp_ns, segment_start_seq=self._seq(keyframe.segment_start),
                segment_end_seq=self._seq(keyframe.segment_end), error=keyframe.error,
                jpeg_base64=Keyframe.encode_jpeg(keyframe.jpeg)))
            self.keyframes += 1
        if result.boundary is not None:
            self._segment_start = result.boundary.frame
            self._frames = {f: v for f, v in self._frames.items() if f >= self._segment_start}
