"""One MCAP file of bus traffic: every registry topic as a channel with its schema and encoding
from the registry, payloads verbatim, ZSTD in 1 MiB chunks, and the session's metadata.

A file a writer finished ends with the MCAP magic; one whose writer was killed does not, and
`is_finished` tells them apart without parsing the whole file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from mcap.writer import CompressionType, Writer

from firmware_bridge.bus.topics import TopicSpec

MAGIC = b"\x89MCAP0\r\n"
CHUNK_BYTES = 1 << 20
SESSION_METADATA = "ease.session"
#: Message encodings as MCAP names them (schema encodings are the registry's own).
MESSAGE_ENCODING = {"json": "json", "protobuf": "protobuf"}


def is_finished(path: Path) -> bool:
    """True if `path` ends with the MCAP magic, as a file whose writer called finish() does."""
    size = path.stat().st_size
    if size < 2 * len(MAGIC):
        return False
    with path.open("rb") as f:
        f.seek(-len(MAGIC), 2)
        return f.read() == MAGIC


@dataclass
class ChannelCount:
    messages: int = 0
    bytes: int = 0


class McapFile:
    """Writes one file; channels are registered on a topic's first message."""

    def __init__(self, path: Path, metadata: dict[str, str], chunk_bytes: int = CHUNK_BYTES) -> None:
        self.path = path
        self._stream: BinaryIO = path.open("wb")
        self._writer = Writer(self._stream, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="ease-locobot")
        self._writer.add_metadata(SESSION_METADATA, metadata)
        self._channels: dict[str, int] = {}
        self.counts: dict[str, ChannelCount] = {}
        self.bytes_in = 0
        self.first_ns: int | None = None

    def _channel(self, spec: TopicSpec, key: str) -> int:
        if key not in self._channels:
            schema = self._writer.register_schema(spec.schema_name, spec.schema_encoding,
                                                  spec.message.schema_bytes())
            self._channels[key] = self._writer.register_channel(key, MESSAGE_ENCODING[spec.encoding], schema,
                                                                {"topic": spec.name})
            self.counts[key] = ChannelCount()
        return self._channels[key]

    def write(self, spec: TopicSpec, key: str, payload: bytes, log_ns: int, publish_ns: int,
              seq: int) -> None:
        channel = self._channel(spec, key)
        self._writer.add_message(channel, log_time=log_ns, data=payload, publish_time=publish_ns,
                                 sequence=seq & 0xFFFFFFFF)
        count = self.counts[key]
        count.messages += 1
        count.bytes += len(payload)
        self.bytes_in += len(payload)
        if self.first_ns is None:
            self.first_ns = log_ns

    def finish(self) -> None:
        try:
            self._writer.finish()
        finally:
            self._stream.close()
