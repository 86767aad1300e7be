"""`ease record`'s engine: subscribe to registry topics, write what arrives to MCAP, rotate files
by size or duration, and count per topic what came, what was written and what was lost.

Every payload is decoded once (a message that breaks the contract is counted and not written:
a recording holds only what the bus contract allows) and written verbatim. Privacy mode leaves
the raw camera topics out; keyframes and everything else stay.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from firmware_bridge.bus.node import Node, TopicSubscription
from firmware_bridge.bus.topics import Topic, all_specs
from firmware_bridge.record.mcap_file import McapFile

#: The camera's raw frames: what privacy mode keeps out of a recording (depth too: it shows a
#: person's shape and face as relief).
PRIVATE_TOPICS = frozenset({Topic.CAMERA_COLOR, Topic.CAMERA_COLOR_JPEG, Topic.CAMERA_DEPTH})
#: Room for bursts: a subscription drops its oldest sample beyond this (and the drop is counted).
QUEUE = 4096


@dataclass(frozen=True)
class RecordConfig:
    out: Path
    topics: tuple[Topic, ...] = field(default_factory=lambda: tuple(s.topic for s in all_specs()))
    privacy: bool = False
    max_bytes: int | None = None  # rotate after this many payload bytes
    max_seconds: float | None = None  # rotate after this long

    def recorded_topics(self) -> tuple[Topic, ...]:
        return tuple(t for t in self.topics if not (self.privacy and t in PRIVATE_TOPICS))


@dataclass
class TopicStats:
    messages: int = 0  # written
    bytes: int = 0


class Recorder:
    def __init__(self, node: Node, config: RecordConfig, metadata: dict[str, str]) -> None:
        self.config = config
        self.metadata = dict(metadata, privacy=str(config.privacy).lower(),
                             topics=",".join(t.value for t in config.recorded_topics()))
        self._subscriptions: dict[Topic, TopicSubscription] = {
            topic: node.subscribe(topic, capacity=QUEUE) for topic in config.recorded_topics()}
        self.stats = {topic: TopicStats() for topic in self._subscriptions}
        self.files: list[Path] = []
        self._file: McapFile | None = None
        self._opened = 0.0

    def _path(self, index: int) -> Path:
        out = self.config.out
        return out if index == 0 else out.with_name(f"{out.stem}-{index:04d}{out.suffix}")

    def _current(self) -> McapFile:
        rotate = self._file is not None and (
            (self.config.max_bytes is not None and self._file.bytes_in >= self.config.max_bytes)
            or (self.config.max_seconds is not None
                and time.monotonic() - self._opened >= self.config.max_seconds))
        if rotate:
            self._close_file()
        if self._file is None:
            path = self._path(len(self.files))
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = McapFile(path, dict(self.metadata, part=str(len(self.files))))
            self._opened = time.monotonic()
            self.files.append(path)
        return self._file

    def pump(self, timeout: float = 0.05) -> int:
        """Write everything waiting; wait up to `timeout` s when nothing is. Returns messages written."""
        written = 0
        for topic, subscription in self._subscriptions.items():
            stats = self.stats[topic]
            while (item := subscription.recv(0)) is not None:
                header = item.message.header
                self._current().write(subscription.spec, item.key, item.payload, item.received_ns,
                                      header.stamp_ns, header.seq)
                stats.messages += 1
                stats.bytes += item.size
                written += 1
        if not written:
            time.sleep(timeout)
        return written

    def counts(self) -> dict[str, dict[str, int]]:
        """Per topic: messages and bytes written, and those its subscription rejected (they broke
        the contract) or dropped (its queue was full)."""
        return {topic.value: {"messages": self.stats[topic].messages, "bytes": self.stats[topic].bytes,
                              "rejected": subscription.rejected, "dropped": subscription.dropped}
                for topic, subscription in self._subscriptions.items()}

    def _close_file(self) -> None:
        if self._file is not None:
            self._file.finish()
            self._file = None

    def finish(self) -> list[Path]:
        """Write what is still queued, then finish the file (a valid MCAP with its summary)."""
        while self.pump(0.0):
            pass
        if not self.files:
            self._current()  # an empty session is still a valid (empty) recording
        self._close_file()
        return list(self.files)
