"""Dynamixel Protocol 2.0 packets: CRC, byte stuffing, instruction and status packets, and a
streaming parser that resyncs like the vendor's (search the header again after a bad packet).

    instruction: FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAMS... | CRC_L CRC_H
    status:      FF FF FD 00 | ID | LEN_L LEN_H | 0x55 | ERR | PARAMS... | CRC_L CRC_H
"""

from __future__ import annotations

import enum
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 252
STATUS_INSTRUCTION = 0x55
#: Longest packet accepted; LEN above this is taken as noise (the vendor's limit is similar).
MAX_LENGTH = 1024


class Instruction(enum.IntEnum):
    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


def _crc_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return table


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/BUYPASS (polynomial 0x8005, init 0, not reflected), as Protocol 2.0 uses."""
    crc = 0
    table = _CRC_TABLE
    for byte in data:
        crc = ((crc << 8) ^ table[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """FF FF FD becomes FF FF FD FD, so a header never appears inside a packet."""
    return body.replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")


def unstuff(body: bytes) -> bytes:
    return body.replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")


def _check_id(servo_id: int, *, broadcast: bool = True) -> None:
    if not (0 <= servo_id <= MAX_ID or (broadcast and servo_id == BROADCAST_ID)):
        raise ValueError(f"servo id {servo_id} is out of range 0..{MAX_ID}")


def build_packet(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    body = stuff(bytes([instruction]) + params)
    head = HEADER + struct.pack("<BH", servo_id, len(body) + 2)
    packet = head + body
    return packet + struct.pack("<H", crc16(packet))


def instruction_packet(servo_id: int, instruction: Instruction, params: bytes = b"") -> bytes:
    _check_id(servo_id)
    return build_packet(servo_id, int(instruction), params)


def status_packet(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A servo's reply (the emulator's side)."""
    return build_packet(servo_id, STATUS_INSTRUCTION, bytes([error]) + params)


def _u16(value: int, name: str) -> bytes:
    if not 0 <= value <= 0xFFFF:
        raise ValueError(f"{name} {value} is out of range 0..65535")
    return struct.pack("<H", value)


def ping_packet(servo_id: int) -> bytes:
    return instruction_packet(servo_id, Instruction.PING)


def read_packet(servo_id: int, address: int, length: int) -> bytes:
    return instruction_packet(servo_id, Instruction.READ, _u16(address, "address") + _u16(length, "length"))


def write_packet(servo_id: int, address: int, data: bytes) -> bytes:
    return instruction_packet(servo_id, Instruction.WRITE, _u16(address, "address") + bytes(data))


def reg_write_packet(servo_id: int, address: int, data: bytes) -> bytes:
    return instruction_packet(servo_id, Instruction.REG_WRITE, _u16(address, "address") + bytes(data))


def action_packet(servo_id: int = BROADCAST_ID) -> bytes:
    return instruction_packet(servo_id, Instruction.ACTION)


def reboot_packet(servo_id: int) -> bytes:
    return instruction_packet(servo_id, Instruction.REBOOT)


def factory_reset_packet(servo_id: int, mode: int = 0x02) -> bytes:
    """mode 0xFF resets everything, 0x01 all but ID, 0x02 all but ID and baud rate."""
    return instruction_packet(servo_id, Instruction.FACTORY_RESET, bytes([mode]))


def clear_packet(servo_id: int) -> bytes:
    """Reset the multi-turn position count (the only CLEAR the X-series knows)."""
    return instruction_packet(servo_id, Instruction.CLEAR, b"\x01\x44\x58\x4c\x22")


def _sync_read(instruction: Instruction, address: int, length: int, ids: Iterable[int]) -> bytes:
    id_list = list(ids)
    for servo_id in id_list:
        _check_id(servo_id, broadcast=False)
    if not id_list:
        raise ValueError("a sync read needs at least one servo id")
    return instruction_packet(BROADCAST_ID, instruction,
                              _u16(address, "address") + _u16(length, "length") + bytes(id_list))


def sync_read_packet(address: int, length: int, ids: Iterable[int]) -> bytes:
    return _sync_read(Instruction.SYNC_READ, address, length, ids)


def fast_sync_read_packet(address: int, length: int, ids: Iterable[int]) -> bytes:
    return _sync_read(Instruction.FAST_SYNC_READ, address, length, ids)


def sync_write_packet(address: int, length: int, data: Mapping[int, bytes]) -> bytes:
    params = bytearray(_u16(address, "address") + _u16(length, "length"))
    for servo_id, value in data.items():
        _check_id(servo_id, broadcast=False)
        if len(value) != length:
            raise ValueError(f"servo {servo_id}: {len(value)} data bytes for a {length}-byte sync write")
        params += bytes([servo_id]) + bytes(value)
    return instruction_packet(BROADCAST_ID, Instruction.SYNC_WRITE, bytes(params))


def _bulk_read(instruction: Instruction, requests: Iterable[tuple[int, int, int]]) -> bytes:
    params = bytearray()
    for servo_id, address, length in requests:
        _check_id(servo_id, broadcast=False)
        params += bytes([servo_id]) + _u16(address, "address") + _u16(length, "length")
    if not params:
        raise ValueError("a bulk read needs at least one request")
    return instruction_packet(BROADCAST_ID, instruction, bytes(params))


def bulk_read_packet(requests: Iterable[tuple[int, int, int]]) -> bytes:
    return _bulk_read(Instruction.BULK_READ, requests)


def fast_bulk_read_packet(requests: Iterable[tuple[int, int, int]]) -> bytes:
    return _bulk_read(Instruction.FAST_BULK_READ, requests)


def bulk_write_packet(writes: Iterable[tuple[int, int, bytes]]) -> bytes:
    params = bytearray()
    for servo_id, address, data in writes:
        _check_id(servo_id, broadcast=False)
        params += bytes([servo_id]) + _u16(address, "address") + _u16(len(data), "length") + bytes(data)
    return instruction_packet(BROADCAST_ID, Instruction.BULK_WRITE, bytes(params))


@dataclass(frozen=True)
class Packet:
    """A parsed packet, instruction or status; `params` are unstuffed."""

    id: int
    instruction: int
    params: bytes

    @property
    def is_status(self) -> bool:
        return self.instruction == STATUS_INSTRUCTION


class StatusErrorCode(enum.IntEnum):
    NONE = 0
    RESULT_FAIL = 1
    INSTRUCTION = 2
    CRC = 3
    DATA_RANGE = 4
    DATA_LENGTH = 5
    DATA_LIMIT = 6
    ACCESS = 7


@dataclass(frozen=True)
class StatusPacket:
    id: int
    error: int  # the raw error byte
    params: bytes

    @property
    def alert(self) -> bool:
        """The servo has a hardware error: read Hardware Error Status (address 70)."""
        return bool(self.error & 0x80)

    @property
    def code(self) -> StatusErrorCode:
        try:
            return StatusErrorCode(self.error & 0x7F)
        except ValueError:
            return StatusErrorCode.RESULT_FAIL


class PacketError(ValueError):
    """Bytes that are not one valid packet."""


def parse_status(data: bytes) -> StatusPacket:
    """Exactly one status packet, checked (header, length, CRC, instruction 0x55)."""
    parser = PacketParser()
    packets = parser.feed(data)
    if len(packets) != 1 or parser.pending:
        raise PacketError(f"expected one status packet, found {len(packets)} in {data.hex(' ')}")
    packet = packets[0]
    if not packet.is_status or not packet.params:
        raise PacketError(f"packet from id {packet.id} is not a status packet")
    return StatusPacket(packet.id, packet.params[0], packet.params[1:])


class PacketParser:
    """Finds packets in a byte stream; never raises. Counts what it had to throw away."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.crc_errors = 0
        self.bytes_skipped = 0
        self.bad_lengths = 0

    @property
    def pending(self) -> int:
        return len(self._buffer)

    def clear(self) -> None:
        self.bytes_skipped += len(self._buffer)
        self._buffer.clear()

    def feed(self, data: bytes) -> list[Packet]:
        buffer = self._buffer
        buffer += data
        packets: list[Packet] = []
        while True:
            start = buffer.find(HEADER)
            if start < 0:
                keep = next((n for n in (3, 2, 1) if buffer.endswith(HEADER[:n])), 0)
                self.bytes_skipped += len(buffer) - keep
                del buffer[: len(buffer) - keep]
                return packets
            if start:
                self.bytes_skipped += start
                del buffer[:start]
            if len(buffer) < 7:
                return packets
            length = buffer[5] | (buffer[6] << 8)
            if length < 3 or length > MAX_LENGTH:  # INST + CRC at the least
                self.bad_lengths += 1
                self.bytes_skipped += 1
                del buffer[:1]
                continue
            end = 7 + length
            if len(buffer) < end:
                return packets
            received = buffer[end - 2] | (buffer[end - 1] << 8)
            if crc16(memoryview(buffer)[: end - 2]) != received:
                self.crc_errors += 1
                self.bytes_skipped += 1
                del buffer[:1]
                continue
            body = unstuff(bytes(buffer[7 : end - 2]))
            packets.append(Packet(buffer[4], body[0], body[1:]))
            del buffer[:end]
