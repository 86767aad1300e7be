"""Playing a recording back onto the bus with its original timing (scaled by `rate`), so a
recorded session can be run through the agent exactly as it ran live. Payloads go out verbatim,
headers included (stamps and sequence numbers are the recording's), each checked against its
topic's contract first."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

from firmware_bridge.bus.errors import InvalidMessageError
from firmware_bridge.bus.node import Node, TopicPublisher
from firmware_bridge.bus.topics import Topic
from firmware_bridge.record.mcap_file import RecordingError, check_readable, read_messages


class ReplayError(RecordingError):
    pass


@dataclass(frozen=True)
class ReplayConfig:
    path: Path
    rate: float = 1.0  # 2.0 plays twice as fast
    loop: bool = False
    topics: tuple[Topic, ...] | None = None  # None: every recorded registry topic
    start_s: float = 0.0  # skip this much, counted from the first message of the chosen topics

    def __post_init__(self) -> None:
        if not self.rate > 0:
            raise ReplayError("--rate must be above 0")
        if self.start_s < 0:
            raise ReplayError("--start must be 0 or more seconds")


@dataclass
class ReplayStats:
    published: int = 0
    rejected: int = 0  # recorded payloads that break the contract now (not sent)
    passes: int = 0


class Replayer:
    def __init__(self, node: Node, config: ReplayConfig) -> None:
        check_readable(config.path)
        self.node, self.config = node, config
        self.stats = ReplayStats()
        self._publishers: dict[Topic, TopicPublisher] = {}

    def _publisher(self, topic: Topic) -> TopicPublisher:
        if topic not in self._publishers:
            self._publishers[topic] = self.node.publisher(topic)
        return self._publishers[topic]

    def run(self, stop: threading.Event | None = None) -> ReplayStats:
        stop = stop or threading.Event()
        while not stop.is_set():
            before = self.stats.published
            self._one_pass(stop)
            if stop.is_set():
                break
            self.stats.passes += 1
            if self.stats.published == before:
                raise ReplayError(f"nothing to replay in {self.config.path}: no message of the chosen topics "
                                  f"after {self.config.start_s:g} s")
            if not self.config.loop:
                break
        return self.stats

    def _one_pass(self, stop: threading.Event) -> None:
        first_ns: int | None = None
        started = time.monotonic()
        skip_ns = int(self.config.start_s * 1e9)
        for topic, log_ns, payload in read_messages(self.config.path, self.config.topics):
            if first_ns is None:
                first_ns = log_ns
            offset_ns = log_ns - first_ns - skip_ns
            if offset_ns < 0:
                continue
            delay = started + offset_ns / 1e9 / self.config.rate - time.monotonic()
            if delay > 0 and stop.wait(delay):
                return
            try:
                self._publisher(topic).publish_payload(payload)
            except InvalidMessageError:
                self.stats.rejected += 1
                continue
            self.stats.published += 1
