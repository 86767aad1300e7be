"""Reading a recording record by record, front to back, past whatever is damaged.

A recording can end torn (its writer was killed in the middle of a record) or be damaged in the
middle (a flipped bit on the disk, a bad copy). Neither may cost more than the damaged part:
each chunk is checked (its framing, its decompression and its CRC) before its records are used,
a damaged chunk whose framing holds is stepped over by its own length, and where a record's
framing itself is broken the reader looks for the next plausible chunk header and goes on from
there. What could not be read is reported as `Damage`: where, why, and the log times and number
of the messages lost, where the file still says them (the chunk's header, the message index
records that follow a chunk, or the summary of a finished file).

mcap's own readers stop at the first such error (and an unchecked chunk can decompress to
garbage without any error), so this module checks and frames records itself and leaves the
record layouts to mcap's record classes.
"""

from __future__ import annotations

import io
import mmap
import struct
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Message,
    MessageIndex,
    Metadata,
    Schema,
)
from mcap.stream_reader import MAGIC_SIZE, breakup_chunk
from mcap.summary import Summary
from mcap.writer import MCAP0_MAGIC

#: What reading a damaged record raises: mcap's errors, its CRC check (a ValueError, as a bad
#: UTF-8 string is), zstd's, and struct's on a short field.
DAMAGE_ERRORS: tuple[type[Exception], ...] = (McapError, ValueError, zstandard.ZstdError, struct.error)

_RECORD = struct.Struct("<BQ")  # every record: opcode, body length
_CHUNK_FIXED = struct.Struct("<QQQII")  # start time, end time, uncompressed size, CRC, compression length
_U64 = struct.Struct("<Q")
_FOOTER_BYTES = _RECORD.size + 8 + 8 + 4
_COMPRESSIONS = (b"", b"zstd", b"lz4")
MAGIC = MCAP0_MAGIC  # at both ends of an MCAP file
#: A chunk claiming more than this uncompressed is refused rather than allocated: the recorder's
#: chunks are 1 MiB plus at most one message, and a damaged size field must not exhaust memory.
MAX_CHUNK_BYTES = 1 << 30

#: Records outside chunks in a data section, and how mcap reads each body.
_OUTSIDE_CHUNKS: dict[int, Callable[[ReadDataStream, int], McapRecord]] = {
    Opcode.HEADER: lambda stream, _: Header.read(stream),
    Opcode.SCHEMA: lambda stream, _: Schema.read(stream),
    Opcode.CHANNEL: lambda stream, _: Channel.read(stream),
    Opcode.MESSAGE: Message.read,
    Opcode.ATTACHMENT: lambda stream, _: Attachment.read(stream),
    Opcode.METADATA: lambda stream, _: Metadata.read(stream),
    Opcode.MESSAGE_INDEX: lambda stream, _: MessageIndex.read(stream),
    Opcode.DATA_END: lambda stream, _: DataEnd.read(stream),
}


@dataclass(frozen=True)
class Damage:
    """A part of a recording that could not be read."""

    offset: int  # the file offset of the first unreadable byte (a chunk's record header)
    resume: int  # where reading went on (the file's size where nothing readable followed)
    reason: str
    start_ns: int | None = None  # log times of the lost messages, where the file still says them
    end_ns: int | None = None
    messages: int | None = None  # how many were lost, where the file still says

    def describe(self) -> str:
        span = "" if self.start_ns is None or self.end_ns is None else (
            f", log time {_clock(self.start_ns)} to {_clock(self.end_ns)} "
            f"({(self.end_ns - self.start_ns) / 1e9:.3f} s)")
        count = "an unknown number of messages" if self.messages is None else f"{self.messages} messages"
        return f"bytes {self.offset}-{self.resume}{span}, {count}: {self.reason}"


def _clock(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, tz=UTC).isoformat(timespec="milliseconds")


def _reason(exc: Exception) -> str:
    return f"{type(exc).__name__}: {exc}"


@contextmanager
def mapped(path: Path) -> Iterator[bytes | mmap.mmap]:
    """The file's bytes, mapped rather than read: a recording can be larger than memory."""
    with path.open("rb") as f:
        if path.stat().st_size == 0:
            yield b""  # mmap refuses an empty file
            return
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as view:
            yield view


def chunk_at(view: bytes | mmap.mmap, pos: int, length: int | None = None) -> Chunk | None:
    """The chunk record at `pos` if its header is consistent (lengths that add up and lie within
    the file, a known compression, start time <= end time), else None. Consistency is all that is
    checked here: random bytes almost never pass it, which is what makes it a resync point.
    `length`, the body length a summary's chunk index gives, overrides the record's own opcode and
    length (which may be the damaged bytes)."""
    body = pos + _RECORD.size
    if body + _CHUNK_FIXED.size > len(view):
        return None
    opcode, own_length = _RECORD.unpack_from(view, pos)
    if length is None and opcode != Opcode.CHUNK:
        return None
    length = own_length if length is None else length
    if body + length > len(view):
        return None
    start_ns, end_ns, uncompressed_size, crc, name_length = _CHUNK_FIXED.unpack_from(view, body)
    name_at = body + _CHUNK_FIXED.size
    compression = bytes(view[name_at:name_at + name_length]) if name_length <= 4 else None
    if compression not in _COMPRESSIONS or start_ns > end_ns:
        return None
    data_at = name_at + name_length + _U64.size
    (data_length,) = _U64.unpack_from(view, data_at - _U64.size)
    if data_at + data_length != body + length:  # no writer pads a chunk: a damaged length shows here
        return None
    return Chunk(compression=compression.decode(), data=bytes(view[data_at:data_at + data_length]),
                 message_start_time=start_ns, message_end_time=end_ns, uncompressed_crc=crc,
                 uncompressed_size=uncompressed_size)


def chunk_records(chunk: Chunk) -> list[McapRecord]:
    """The records inside `chunk`, once it decompresses to the size and the CRC its header gives;
    raises one of DAMAGE_ERRORS otherwise (an unchecked chunk can decompress to garbage)."""
    if chunk.uncompressed_size > MAX_CHUNK_BYTES:
        raise McapError(f"the chunk claims {chunk.uncompressed_size} bytes uncompressed")
    if chunk.compression == "zstd":
        claimed = zstandard.frame_content_size(chunk.data)  # -1: the frame does not say
        if claimed not in (-1, chunk.uncompressed_size):
            raise McapError(f"the chunk's zstd frame claims {claimed} bytes, its header "
                            f"{chunk.uncompressed_size}")
    return breakup_chunk(chunk, validate_crc=True)


def _frame(view: bytes | mmap.mmap, pos: int) -> tuple[int, int] | None:
    """(opcode, body length) of the record at `pos`; None if it runs past the end of the file."""
    if pos + _RECORD.size > len(view):
        return None
    opcode, length = _RECORD.unpack_from(view, pos)
    return None if pos + _RECORD.size + length > len(view) else (opcode, length)


def _body(view: bytes | mmap.mmap, pos: int, length: int) -> ReadDataStream:
    """The body of a framed record, as mcap's record classes read one."""
    body = pos + _RECORD.size
    return ReadDataStream(io.BytesIO(view[body:body + length]))


def _indexed_messages(view: bytes | mmap.mmap, index: ChunkIndex) -> int | None:
    """How many messages the message index records of a chunk list; None if one is unreadable."""
    total = 0
    for offset in index.message_index_offsets.values():
        framed = _frame(view, offset)
        if framed is None or framed[0] != Opcode.MESSAGE_INDEX:
            return None
        try:
            total += len(MessageIndex.read(_body(view, offset, framed[1])).records)
        except DAMAGE_ERRORS:
            return None
    return total


class SummaryDamage(McapError):
    """The summary or footer of a finished file is damaged."""

    def __init__(self, offset: int, message: str) -> None:
        super().__init__(message)
        self.offset = offset  # where the damaged summary (or footer) starts


def _summary(view: bytes | mmap.mmap, path: Path) -> Summary | None:
    """The summary of a finished file, its CRC checked against the footer's; None where the file
    has none. Raises SummaryDamage where the summary or the footer is damaged."""
    footer_at = len(view) - MAGIC_SIZE - _FOOTER_BYTES
    framed = _frame(view, footer_at) if footer_at >= MAGIC_SIZE else None
    if framed is None or framed[0] != Opcode.FOOTER:
        raise SummaryDamage(max(footer_at, 0), "no footer before the closing magic")
    footer = Footer.read(_body(view, footer_at, framed[1]))
    if footer.summary_start == 0:
        return None
    if not MAGIC_SIZE <= footer.summary_start <= footer_at:
        raise SummaryDamage(footer_at, f"the footer points its summary at byte {footer.summary_start}")
    # The footer's CRC covers the summary and the footer itself up to the CRC field.
    crc = zlib.crc32(view[footer.summary_start:len(view) - MAGIC_SIZE - 4])
    if footer.summary_crc not in (0, crc):
        raise SummaryDamage(footer.summary_start,
                            f"the summary's CRC is {crc}, the footer says {footer.summary_crc}")
    try:
        with path.open("rb") as f:
            return make_reader(f).get_summary()
    except DAMAGE_ERRORS as exc:  # a summary written without a CRC can still be garbage
        raise SummaryDamage(footer.summary_start, _reason(exc)) from None


def trusted_summary(path: Path) -> Summary | None:
    """The summary of a finished file if it is intact; None for an unfinished or damaged one."""
    with mapped(path) as view:
        if not ends_with_magic(view):
            return None
        try:
            return _summary(view, path)
        except SummaryDamage:
            return None


def ends_with_magic(view: bytes | mmap.mmap) -> bool:
    """As a file does whose writer called finish()."""
    return len(view) >= 2 * MAGIC_SIZE and view[-MAGIC_SIZE:] == MAGIC


def first_damage(path: Path) -> Damage | None:
    """The first damaged part of a finished recording, or None if all of it is intact: its
    summary and footer (CRC-checked) and every record of its data section, each chunk
    decompressed and CRC-checked. Costs one decompression of the file, which refuses a damaged
    file before anything is made of it."""
    with mapped(path) as view:
        try:
            summary = _summary(view, path)
        except SummaryDamage as exc:
            return Damage(exc.offset, len(view), f"its summary or footer: {exc}")
        scan = RecordScan(view, summary)
        for _ in scan.records():
            pass
        return scan.damage[0] if scan.damage else None


class RecordScan:
    """The readable records of a recording's data section in file order, chunks opened into their
    records. After iterating, `damage` lists what was skipped and `torn` says whether the file
    ends inside a record (its writer stopped mid-write: at most the open chunk is lost)."""

    def __init__(self, view: bytes | mmap.mmap, summary: Summary | None = None) -> None:
        self._view = view
        self._summarised = summary is not None
        self._indexes = sorted(summary.chunk_indexes, key=lambda i: i.chunk_start_offset) if summary else []
        #: Body lengths of the chunks an intact summary lists, by offset: they frame those chunks
        #: even where a chunk's own record header is damaged.
        self._indexed = {i.chunk_start_offset: i.chunk_length - _RECORD.size for i in self._indexes}
        self._finished = ends_with_magic(view)
        self.damage: list[Damage] = []
        self.torn = False

    def records(self) -> Iterator[McapRecord]:
        pos = MAGIC_SIZE
        counting = False  # the message index records after a damaged chunk say what it held
        while pos < len(self._view):
            indexed = self._indexed.get(pos)
            framed = _frame(self._view, pos) if indexed is None else (Opcode.CHUNK, indexed)
            is_chunk = framed is not None and framed[0] == Opcode.CHUNK
            chunk = chunk_at(self._view, pos, indexed) if is_chunk else None
            record = None if chunk is not None or framed is None else self._outside_chunk(pos, *framed)
            if framed is None or (chunk is None and record is None):  # the framing is broken here
                resume = self._next_chunk(pos + 1)
                if resume is None and not self._finished and (framed is None or self._only_zeros_from(pos)):
                    self.torn = True  # the last record runs past the end, or into zeros: the writer stopped
                    return
                lost = self._unframed(pos, len(self._view) if resume is None else resume)
                if lost is not None:
                    self.damage.append(lost)
                if resume is None:
                    return
                pos, counting = resume, False
                continue
            start, pos = pos, pos + _RECORD.size + framed[1]
            if chunk is not None:
                try:
                    records = chunk_records(chunk)
                except DAMAGE_ERRORS as exc:
                    if not self._finished and self._only_zeros_from(pos):
                        self.torn = True  # the open chunk, its last blocks never written
                        return
                    self.damage.append(Damage(start, pos, _reason(exc), chunk.message_start_time,
                                              chunk.message_end_time))
                    counting = True
                    continue
                counting = False
                yield from records
            elif isinstance(record, DataEnd):
                return  # the rest is the summary, which reading the data does not need
            elif isinstance(record, MessageIndex) and counting:
                last = self.damage[-1]
                self.damage[-1] = replace(last, messages=(last.messages or 0) + len(record.records))
            elif record is not None:
                counting = False
                yield record

    def _only_zeros_from(self, pos: int) -> bool:
        """Whether nothing but zeros follows `pos`: a power cut can leave a file's length written
        but not its last blocks, which then read as zeros (and a torn file may have nothing)."""
        tail = self._view[pos:]
        return tail.count(0) == len(tail)

    def _outside_chunk(self, pos: int, opcode: int, length: int) -> McapRecord | None:
        """The data-section record at `pos` other than a chunk; None where it is not one or does not parse."""
        if opcode not in _OUTSIDE_CHUNKS:
            return None
        try:
            return _OUTSIDE_CHUNKS[opcode](_body(self._view, pos, length), length)
        except DAMAGE_ERRORS:
            return None

    def _next_chunk(self, start: int) -> int | None:
        """The offset of the next plausible chunk record at or after `start`."""
        at = self._view.find(bytes([Opcode.CHUNK]), start)
        while at != -1:
            if chunk_at(self._view, at) is not None:
                return at
            at = self._view.find(bytes([Opcode.CHUNK]), at + 1)
        return None

    def _unframed(self, offset: int, resume: int) -> Damage | None:
        """Damage where records could not be framed, with what it held from an intact summary's
        chunk index; None where that index lists no chunk there (no message was lost, as when a
        message index record is what was damaged)."""
        reason = f"no readable record from byte {offset}"
        lost = [i for i in self._indexes if offset <= i.chunk_start_offset < resume]
        if not lost:
            return None if self._summarised else Damage(offset, resume, reason)
        counts = [_indexed_messages(self._view, i) for i in lost]
        return Damage(offset, resume, reason, min(i.message_start_time for i in lost),
                      max(i.message_end_time for i in lost),
                      None if None in counts else sum(c for c in counts if c is not None))
