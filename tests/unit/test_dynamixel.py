"""Dynamixel Protocol 2.0: reference vectors, CRC, stuffing, status parsing, a resyncing parser."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge.protocols import dynamixel as d
from firmware_bridge.protocols.dynamixel.control_table import (
    TABLES,
    ServoModel,
    rad_s_to_velocity_units,
    velocity_units_to_rad_s,
)

VECTORS = [
    (d.ping_packet(1), "ff ff fd 00 01 03 00 01 19 4e"),
    (d.read_packet(1, 132, 4), "ff ff fd 00 01 07 00 02 84 00 04 00 1d 15"),
    (d.write_packet(1, 64, bytes([1])), "ff ff fd 00 01 06 00 03 40 00 01 db 66"),
    (d.write_packet(1, 116, (2048).to_bytes(4, "little")), "ff ff fd 00 01 09 00 03 74 00 00 08 00 00 42 89"),
    (d.sync_read_packet(132, 4, [1, 2]), "ff ff fd 00 fe 09 00 82 84 00 04 00 01 02 ce fa"),
    (d.status_packet(1, 0, bytes([0x24, 0x04, 0x2E])), "ff ff fd 00 01 07 00 55 00 24 04 2e fe df"),
]


@pytest.mark.parametrize(("packet", "expected"), VECTORS)
def test_reference_vectors(packet: bytes, expected: str) -> None:
    assert packet.hex(" ") == expected


def test_crc_check_value() -> None:
    assert d.crc16(b"123456789") == 0xFEE8


def test_ping_status_parses_to_model_and_firmware() -> None:
    status = d.parse_status(bytes.fromhex("ff ff fd 00 01 07 00 55 00 24 04 2e fe df"))
    assert (status.id, status.error, status.params) == (1, 0, bytes([0x24, 0x04, 0x2E]))
    assert int.from_bytes(status.params[:2], "little") == 1060


def test_corrupted_status_is_refused() -> None:
    data = bytearray.fromhex("ff ff fd 00 01 07 00 55 00 24 04 2e fe df")
    data[-1] ^= 1
    with pytest.raises(d.PacketError):
        d.parse_status(bytes(data))


def test_a_header_inside_data_is_stuffed_and_comes_back() -> None:
    packet = d.write_packet(1, 116, b"\xff\xff\xfd\x00")
    assert b"\xff\xff\xfd\xfd\x00" in packet  # stuffed on the wire (the vendor SDK forgets to)
    (parsed,) = d.PacketParser().feed(packet)
    assert parsed.params == b"\x74\x00\xff\xff\xfd\x00"


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=64))
def test_stuffing_round_trips(body: bytes) -> None:
    stuffed = d.stuff(body)
    assert d.unstuff(stuffed) == body
    assert b"\xff\xff\xfd\x00" not in stuffed or b"\xff\xff\xfd\xfd" in stuffed


def test_status_error_byte_names_the_error_and_the_alert() -> None:
    status = d.StatusPacket(3, 0x80 | 0x07, b"")
    assert status.alert and status.code is d.StatusErrorCode.ACCESS
    error = d.errors.STATUS_ERRORS[status.code](3, "write at 11")
    assert isinstance(error, d.AccessError) and "servo 3: access error" in str(error)
    assert "torque is on" in str(error)


packets_strategy = st.lists(
    st.tuples(st.integers(0, 252), st.binary(max_size=24)), min_size=1, max_size=5
).map(lambda items: [(i, params) for i, params in items])


@settings(max_examples=60, deadline=None)
@given(packets_strategy, st.lists(st.binary(max_size=12).map(lambda b: b.replace(b"\xff", b"\x00")),
                                  min_size=5, max_size=5))
def test_valid_packets_among_garbage_all_come_out_at_every_split(items, garbage) -> None:
    pairs = zip(garbage, items, strict=False)
    stream = b"".join(g + d.status_packet(i, 0, params) for g, (i, params) in pairs)
    expected = [(i, bytes([0]) + params) for i, params in items]
    for split in range(len(stream) + 1):
        parser = d.PacketParser()
        got = parser.feed(stream[:split]) + parser.feed(stream[split:])
        assert [(pk.id, pk.params) for pk in got] == expected, split


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(max_size=64), max_size=6))
def test_any_bytes_never_raise(chunks: list[bytes]) -> None:
    parser = d.PacketParser()
    for chunk in chunks:
        for packet in parser.feed(chunk):
            assert 0 <= packet.id <= 255


def test_builders_refuse_bad_arguments() -> None:
    with pytest.raises(ValueError, match="servo id"):
        d.ping_packet(253)
    with pytest.raises(ValueError, match="3 data bytes"):
        d.sync_write_packet(116, 4, {1: b"\x00\x00\x00"})
    with pytest.raises(ValueError, match="at least one"):
        d.sync_read_packet(132, 4, [])


def test_every_instruction_builds_a_parsable_packet() -> None:
    built = [
        d.reg_write_packet(1, 116, b"\x00\x08\x00\x00"), d.action_packet(), d.reboot_packet(1),
        d.factory_reset_packet(1), d.clear_packet(1), d.fast_sync_read_packet(132, 4, [1, 2]),
        d.bulk_read_packet([(1, 132, 4), (2, 128, 4)]), d.fast_bulk_read_packet([(1, 132, 4)]),
        d.bulk_write_packet([(1, 116, b"\x00\x08\x00\x00")]),
        d.sync_write_packet(116, 4, {1: b"\x00\x08\x00\x00", 2: b"\x00\x04\x00\x00"}),
    ]
    instructions = [d.PacketParser().feed(packet)[0].instruction for packet in built]
    assert instructions == [0x04, 0x05, 0x08, 0x06, 0x10, 0x8A, 0x92, 0x9A, 0x93, 0x83]


def test_control_tables_and_units() -> None:
    xm, xl = TABLES[ServoModel.XM430_W350], TABLES[ServoModel.XL430_W250]
    assert xm["present_position"].address == 132 and xm["present_current"].address == 126
    assert xl["present_load"].address == 126
    with pytest.raises(KeyError, match="present_current"):
        xl["present_current"]
    assert xm["torque_enable"].address == 64 and not xm["torque_enable"].eeprom
    assert xm["operating_mode"].eeprom
    assert d.ticks_to_radians(2048) == 0.0 and d.ticks_to_radians(3072) == pytest.approx(3.14159265 / 2)
    assert d.radians_to_ticks(-3.14159265 / 2) == 1024
    assert velocity_units_to_rad_s(rad_s_to_velocity_units(3.0)) == pytest.approx(3.0, abs=0.025)
    with pytest.raises(ValueError, match="finite"):
        d.radians_to_ticks(float("nan"))
