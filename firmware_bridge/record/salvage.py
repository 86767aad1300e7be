"""Recovering a recording that cannot be read as it is: one whose writer was killed (power cut,
SIGKILL: the file lacks its summary and footer, and its last chunk is torn) or one damaged in the
middle (a flipped byte: that chunk no longer decompresses, or not to its CRC). Everything
readable is rewritten into a valid file; what was lost is reported (`SalvageResult`): the open
chunk at the end, and each damaged part with the log times and number of messages it held where
the file still says them."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel, McapRecord, Message, Metadata, Schema
from mcap.summary import Summary
from mcap.writer import CompressionType, Writer

from firmware_bridge.record.mcap_file import CHUNK_BYTES, MAGIC
from firmware_bridge.record.scan import Damage, RecordScan, mapped, trusted_summary


class SalvageError(Exception):
    pass


@dataclass(frozen=True)
class SalvageResult:
    source: Path
    output: Path
    messages: int  # written to `output`
    channels: int
    truncated: bool  # the file ends inside a record (the chunk its writer had open)
    damage: tuple[Damage, ...] = ()  # damaged parts skipped, in file order
    orphaned: int = 0  # intact messages left out: their channel was defined only in a damaged part
    expected: int | None = None  # the message count of the file's own summary (a finished file)

    @property
    def lost(self) -> int | None:
        """Messages lost, where the file says: against its summary's count, or else from the
        damaged chunks' message indexes when nothing is torn off the end."""
        if self.expected is not None:
            return self.expected - self.messages
        counts = [d.messages for d in self.damage]
        if self.truncated or None in counts:
            return None
        return sum(c for c in counts if c is not None) + self.orphaned


def salvage(source: Path, output: Path) -> SalvageResult:
    if not source.is_file():
        raise SalvageError(f"{source} does not exist")
    if not output.parent.is_dir():
        raise SalvageError(f"the folder for {output} does not exist")
    if output.resolve() == source.resolve():
        raise SalvageError("write the salvaged recording to another file; the original is kept as it is")
    with source.open("rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise SalvageError(f"{source} is not an MCAP file (no MCAP magic at its start)")
    # A finished file's intact summary repeats every schema and channel: with it, the messages of
    # a channel whose definition sat in a damaged chunk are kept all the same.
    summary = trusted_summary(source)
    with mapped(source) as view, output.open("wb") as out:
        scan = RecordScan(view, summary)
        writer = Writer(out, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
        writer.start(profile="", library="ease-locobot salvage")
        # Writer errors (a full disk) are not caught: only the source is expected to be damaged.
        copy = _Copy(writer, summary)
        for record in scan.records():
            copy.add(record)
        writer.finish()
    expected = summary.statistics.message_count if summary and summary.statistics else None
    return SalvageResult(source, output, copy.messages, len(copy.channel_ids), scan.torn, tuple(scan.damage),
                         copy.orphaned, expected)


@dataclass
class _Copy:
    """Rewrites records into `writer`, registering a channel (and its schema) on its first message."""

    writer: Writer
    summary: Summary | None
    schemas: dict[int, Schema] = field(default_factory=dict)  # by the source's ids
    channels: dict[int, Channel] = field(default_factory=dict)
    schema_ids: dict[int, int] = field(default_factory=dict)  # the source's id: the output's
    channel_ids: dict[int, int] = field(default_factory=dict)
    messages: int = 0
    orphaned: int = 0

    def __post_init__(self) -> None:
        if self.summary is not None:
            self.schemas.update(self.summary.schemas)
            self.channels.update(self.summary.channels)

    def add(self, record: McapRecord) -> None:
        if isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            self.channels[record.id] = record
        elif isinstance(record, Metadata):
            self.writer.add_metadata(record.name, dict(record.metadata))
        elif isinstance(record, Message):
            channel_id = self._channel_id(record.channel_id)
            if channel_id is None:
                self.orphaned += 1
                return
            self.writer.add_message(channel_id, log_time=record.log_time, data=record.data,
                                    publish_time=record.publish_time, sequence=record.sequence)
            self.messages += 1

    def _channel_id(self, source_id: int) -> int | None:
        if source_id not in self.channel_ids:
            channel = self.channels.get(source_id)
            schema_id = None if channel is None else self._schema_id(channel.schema_id)
            if channel is None or schema_id is None:
                return None
            self.channel_ids[source_id] = self.writer.register_channel(
                channel.topic, channel.message_encoding, schema_id, dict(channel.metadata))
        return self.channel_ids[source_id]

    def _schema_id(self, source_id: int) -> int | None:
        if source_id == 0:
            return 0  # a channel without a schema
        if source_id not in self.schema_ids:
            schema = self.schemas.get(source_id)
            if schema is None:
                return None
            self.schema_ids[source_id] = self.writer.register_schema(schema.name, schema.encoding,
                                                                     schema.data)
        return self.schema_ids[source_id]
