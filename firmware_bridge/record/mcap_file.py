"""One MCAP file of bus traffic: every registry topic as a channel with its schema and encoding
from the registry, payloads verbatim, ZSTD in 1 MiB chunks, and the session's metadata.

A file a writer finished ends with the MCAP magic; one whose writer was killed does not, and
`is_finished` tells them apart without parsing the whole file. `check_readable` also refuses a
finished file that is damaged inside (a flipped byte in a chunk), naming the salvage command.
"""

from __future__ import annotations

import shlex
from collections.abc import Collection, Iterator
from pathlib import Path
from typing import BinaryIO

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from firmware_bridge.bus.topics import Topic, TopicSpec
from firmware_bridge.record.scan import DAMAGE_ERRORS, MAGIC, Damage, ends_with_magic, first_damage, mapped

CHUNK_BYTES = 1 << 20
SESSION_METADATA = "ease.session"
#: Message encodings as MCAP names them (schema encodings are the registry's own).
MESSAGE_ENCODING = {"json": "json", "protobuf": "protobuf"}


class RecordingError(Exception):
    """A recording that cannot be read as it is (missing, unfinished, damaged)."""


def salvage_command(path: Path) -> str:
    """The command line that recovers `path`, quoted to paste into a shell."""
    return f"ease record --salvage {shlex.quote(str(path))}"


def salvage_hint(path: Path) -> str:
    return (f"{path} is an unfinished recording (its writer was stopped before it finished); "
            f"recover it with `{salvage_command(path)}`")


def damaged_hint(path: Path, what: Damage | str) -> str:
    detail = what.describe() if isinstance(what, Damage) else what
    return (f"{path} is damaged ({detail}); recover everything else in it with `{salvage_command(path)}`, "
            "which skips the damaged parts and reports what they held")


def is_finished(path: Path) -> bool:
    """True if `path` ends with the MCAP magic, as a file whose writer called finish() does."""
    with mapped(path) as view:
        return ends_with_magic(view)


class McapFile:
    """Writes one file; channels are registered on a topic's first message."""

    def __init__(self, path: Path, metadata: dict[str, str], chunk_bytes: int = CHUNK_BYTES) -> None:
        self.path = path
        self._stream: BinaryIO = path.open("wb")
        self._writer = Writer(self._stream, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="ease-locobot")
        self._writer.add_metadata(SESSION_METADATA, metadata)
        self._channels: dict[str, int] = {}
        self.bytes_in = 0  # payload bytes written, for rotation by size

    def _channel(self, spec: TopicSpec, key: str) -> int:
        if key not in self._channels:
            schema = self._writer.register_schema(spec.schema_name, spec.schema_encoding,
                                                  spec.message.schema_bytes())
            self._channels[key] = self._writer.register_channel(key, MESSAGE_ENCODING[spec.encoding], schema,
                                                                {"topic": spec.name})
        return self._channels[key]

    def write(self, spec: TopicSpec, key: str, payload: bytes, log_ns: int, publish_ns: int,
              seq: int) -> None:
        channel = self._channel(spec, key)
        self._writer.add_message(channel, log_time=log_ns, data=payload, publish_time=publish_ns,
                                 sequence=seq & 0xFFFFFFFF)
        self.bytes_in += len(payload)

    def finish(self) -> None:
        try:
            self._writer.finish()
        finally:
            self._stream.close()


def check_readable(path: Path) -> None:
    """Raise RecordingError, saying what to do, unless `path` is a finished MCAP file that is
    intact throughout (every chunk decompressed and CRC-checked: one pass over the file)."""
    if not path.is_file():
        raise RecordingError(f"{path} does not exist")
    if not is_finished(path):
        raise RecordingError(salvage_hint(path))
    with path.open("rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise RecordingError(f"{path} is not an MCAP file (no MCAP magic at its start)")
    damage = first_damage(path)
    if damage is not None:
        raise RecordingError(damaged_hint(path, damage))


def read_messages(path: Path, topics: Collection[Topic] | None = None) -> Iterator[tuple[Topic, int, bytes]]:
    """(registry topic, log time, payload) of a recording in log-time order, for `topics` or all
    registry topics. A damaged chunk (one that does not decompress, or not to its CRC) raises
    RecordingError: check_readable finds one before, this is for a file damaged since."""
    wanted = None if topics is None else {t.value for t in topics}
    with path.open("rb") as f:
        try:
            for _, channel, message in make_reader(f, validate_crcs=True).iter_messages(log_time_order=True):
                name = channel.metadata.get("topic") or channel.topic.split("/", 1)[-1]
                if name in Topic._value2member_map_ and (wanted is None or name in wanted):
                    yield Topic(name), message.log_time, message.data
        except DAMAGE_ERRORS as exc:
            raise RecordingError(damaged_hint(path, f"{type(exc).__name__}: {exc}")) from None
