"""Streaming Kobuki packet parser with the vendor driver's resync rules. It never raises.

- The header search slides one byte at a time (so `AA AA 55` still syncs).
- LEN is one byte, so the vendor's "LEN over 256 clears the buffer" cannot trigger on the wire;
  a packet whose sub-payloads overrun LEN is counted as malformed instead.
- A bad checksum drops the frame: we skip its first header byte and search again, so a real
  packet that a false header (garbage that looks like AA 55 LEN) overlapped is still found.
- An unknown sub-payload, or a known one of the wrong length, is skipped by its length byte
  (forward compatible) and counted.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from firmware_bridge.protocols.kobuki.framing import HEADER, checksum

#: Bytes kept while waiting for a header; anything older is garbage by then.
_MAX_PENDING = 4096


@dataclass
class ParserStats:
    packets: int = 0
    bytes_skipped: int = 0
    checksum_errors: int = 0
    malformed_subpayloads: int = 0
    unknown_subpayloads: int = 0
    overrun_packets: int = 0
    counts_by_id: dict[int, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, int]:
        return {"packets": self.packets, "bytes_skipped": self.bytes_skipped,
                "checksum_errors": self.checksum_errors,
                "malformed_subpayloads": self.malformed_subpayloads,
                "unknown_subpayloads": self.unknown_subpayloads,
                "overrun_packets": self.overrun_packets}


class PacketParser:
    """Turns a byte stream into packets, each a list of decoded sub-payloads.

    `types` are the sub-payload classes to decode (feedback on the host, commands in the
    emulator); each has an `ID` and a `decode(data)` classmethod.
    """

    def __init__(self, types: Iterable[type]) -> None:
        self._types: dict[int, Any] = {t.ID: t for t in types}
        self._buffer = bytearray()
        self.stats = ParserStats()

    def feed(self, data: bytes) -> list[list[Any]]:
        self._buffer += data
        packets: list[list[Any]] = []
        buffer = self._buffer
        while True:
            start = buffer.find(HEADER)
            if start < 0:
                # Keep a trailing AA: it may be the first half of a header.
                keep = 1 if buffer.endswith(HEADER[:1]) else 0
                self.stats.bytes_skipped += len(buffer) - keep
                del buffer[: len(buffer) - keep]
                break
            if start:
                self.stats.bytes_skipped += start
                del buffer[:start]
            if len(buffer) < 3:
                break
            length = buffer[2]
            end = 3 + length + 1
            if len(buffer) < end:
                if len(buffer) > _MAX_PENDING:  # cannot happen with a 1-byte LEN; belt and braces
                    self.stats.bytes_skipped += 1
                    del buffer[:1]
                    continue
                break
            if checksum(buffer[2:end]) != 0:
                self.stats.checksum_errors += 1
                self.stats.bytes_skipped += 1
                del buffer[:1]
                continue
            payload = bytes(buffer[3 : end - 1])
            del buffer[:end]
            packets.append(self._decode_payload(payload))
            self.stats.packets += 1
        return packets

    def _decode_payload(self, payload: bytes) -> list[Any]:
        items: list[Any] = []
        offset = 0
        while offset < len(payload):
            if offset + 2 > len(payload):
                self.stats.overrun_packets += 1
                break
            identifier, size = payload[offset], payload[offset + 1]
            data = payload[offset + 2 : offset + 2 + size]
            offset += 2 + size
            if len(data) < size:
                self.stats.overrun_packets += 1
                break
            kind = self._types.get(identifier)
            if kind is None:
                self.stats.unknown_subpayloads += 1
                continue
            try:
                items.append(kind.decode(data))
            except (ValueError, IndexError):  # MalformedSubPayload / MalformedCommand
                self.stats.malformed_subpayloads += 1
                continue
            self.stats.counts_by_id[identifier] = self.stats.counts_by_id.get(identifier, 0) + 1
        return items
