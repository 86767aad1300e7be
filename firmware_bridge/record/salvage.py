"""Recovering a recording whose writer was killed (power cut, SIGKILL): the file lacks its
summary and footer, so an indexed reader refuses it, but its complete chunks can still be read
front to back. They are rewritten into a valid file; at most the chunk that was open is lost."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcap.reader import NonSeekingReader
from mcap.writer import CompressionType, Writer

from firmware_bridge.record.mcap_file import CHUNK_BYTES, MAGIC


class SalvageError(Exception):
    pass


@dataclass(frozen=True)
class SalvageResult:
    source: Path
    output: Path
    messages: int
    channels: int
    truncated: bool  # the reading stopped at a broken record (the open chunk)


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
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    messages = 0
    intact = _Intact(source)
    with output.open("wb") as out:
        writer = Writer(out, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
        writer.start(profile="", library="ease-locobot salvage")
        for metadata in _metadata(source):
            writer.add_metadata(metadata.name, dict(metadata.metadata))
        # Writer errors (a full disk) are not caught: only the source's torn end is expected.
        for schema, channel, message in intact:
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas.get(channel.schema_id, 0),
                    dict(channel.metadata))
            writer.add_message(channels[channel.id], log_time=message.log_time, data=message.data,
                               publish_time=message.publish_time, sequence=message.sequence)
            messages += 1
        writer.finish()
    return SalvageResult(source, output, messages, len(channels), intact.truncated)


class _Intact:
    """The messages of a recording front to back, up to its first torn record."""

    def __init__(self, source: Path) -> None:
        self.source, self.truncated = source, False

    def __iter__(self):  # type: ignore[no-untyped-def]
        with self.source.open("rb") as f:
            records = NonSeekingReader(f).iter_messages(log_time_order=False)
            while True:
                try:
                    item = next(records)
                except StopIteration:
                    return
                except Exception:  # noqa: BLE001 - whatever a torn record raises (mcap, zstd, struct)
                    self.truncated = True  # the open chunk: everything before it was yielded
                    return
                yield item


def _metadata(source: Path) -> list:  # type: ignore[type-arg]
    """The metadata records near the file's start (written before any message)."""
    found = []
    with source.open("rb") as f:
        try:
            for metadata in NonSeekingReader(f).iter_metadata():
                found.append(metadata)
        except Exception:  # noqa: BLE001 - the torn end of the file, as above
            pass
    return found
