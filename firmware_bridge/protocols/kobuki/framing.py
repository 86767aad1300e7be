"""Kobuki packet framing: 0xAA 0x55 | LEN | sub-payloads | CS, with CS the XOR of LEN..payload."""

from __future__ import annotations

HEADER = b"\xaa\x55"
MAX_PAYLOAD = 255  # LEN is one byte


def checksum(body: bytes) -> int:
    """XOR of LEN and every payload byte (`body` is LEN followed by the payload)."""
    value = 0
    for byte in body:
        value ^= byte
    return value


def frame(payload: bytes) -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"a Kobuki payload holds at most {MAX_PAYLOAD} bytes, got {len(payload)}")
    body = bytes([len(payload)]) + payload
    return HEADER + body + bytes([checksum(body)])


def sub_payload(identifier: int, data: bytes) -> bytes:
    if len(data) > 255:
        raise ValueError("a sub-payload holds at most 255 bytes")
    return bytes([identifier, len(data)]) + data
