"""Kobuki protocol: reference vectors, round trips, the resyncing parser, kinematics, odometry."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge.protocols import kobuki as k
from firmware_bridge.protocols.kobuki.framing import frame, sub_payload

u8, u16, u32 = st.integers(0, 255), st.integers(0, 0xFFFF), st.integers(0, 0xFFFFFFFF)
i8, i16 = st.integers(-128, 127), st.integers(-32768, 32767)
gain = st.integers(0, 4_000_000).map(lambda v: v / 1000)

FEEDBACK_VALUES = st.one_of(
    st.builds(k.BasicSensorData, u16, u8, u8, u8, u16, u16, i8, i8, u8, u8, u8, u8),
    st.builds(k.DockingIR, u8, u8, u8),
    st.builds(k.Inertial, i16, i16),
    st.builds(k.CliffSensors, u16, u16, u16),
    st.builds(k.Current, u8, u8),
    st.builds(k.HardwareVersion, u8, u8, u8),
    st.builds(k.FirmwareVersion, u8, u8, u8),
    st.builds(k.RawGyro, u8, st.lists(st.tuples(u16, u16, u16), min_size=0, max_size=8).map(tuple)),
    st.builds(k.GeneralPurposeInput, u16, st.tuples(u16, u16, u16, u16)),
    st.builds(k.UniqueDeviceId, u32, u32, u32),
    st.builds(k.ControllerInfo, st.booleans(), gain, gain, gain),
)
COMMAND_VALUES = st.one_of(
    st.builds(k.BaseControl, i16, i16),
    st.builds(k.Sound, u16, u8),
    st.builds(k.SoundSequence, st.sampled_from(list(k.SoundSequenceId))),
    st.builds(k.RequestExtra, u16),
    st.builds(k.GeneralPurposeOutput, u16),
    st.builds(k.SetControllerGain, st.booleans(), gain, gain, gain),
    st.just(k.GetControllerGain()),
)


def feedback_packet(*items: object) -> bytes:
    return frame(b"".join(sub_payload(i.ID, i.data()) for i in items))  # type: ignore[attr-defined]


def test_reference_vectors() -> None:
    assert k.encode(k.BaseControl(speed=100, radius=0)).hex(" ") == "aa 55 06 01 04 64 00 00 00 67"
    assert k.encode(k.RequestExtra(0x000B)).hex(" ") == "aa 55 04 09 02 0b 00 04"
    flags = k.ExtraFlag.HARDWARE_VERSION | k.ExtraFlag.FIRMWARE_VERSION | k.ExtraFlag.UNIQUE_ID
    assert int(flags) == 0x0B


@settings(max_examples=300, deadline=None)
@given(st.lists(FEEDBACK_VALUES, min_size=1, max_size=6))
def test_feedback_round_trips_through_the_parser(items: list) -> None:
    payload = b"".join(sub_payload(i.ID, i.data()) for i in items)
    if len(payload) > 255:
        return
    assert k.Parser().feed(frame(payload)) == [items]


@settings(max_examples=300, deadline=None)
@given(st.lists(COMMAND_VALUES, min_size=1, max_size=6))
def test_commands_round_trip_through_the_emulators_parser(commands: list) -> None:
    assert k.CommandParser().feed(k.encode(*commands)) == [commands]


def test_out_of_range_command_values_are_refused() -> None:
    with pytest.raises(ValueError, match="int16"):
        k.encode(k.BaseControl(speed=40000, radius=0))
    with pytest.raises(ValueError, match="uint16"):
        k.encode(k.RequestExtra(0x1_0000))


def _stream_strategy():
    packet = st.lists(FEEDBACK_VALUES, min_size=1, max_size=3).map(
        lambda items: (items, b"".join(sub_payload(i.ID, i.data()) for i in items))
    ).filter(lambda pair: len(pair[1]) <= 255)
    # Garbage without 0xAA cannot start a false header, so every valid packet must come out.
    garbage = st.binary(max_size=20).map(lambda b: b.replace(b"\xaa", b"\x00"))
    return st.lists(st.tuples(garbage, packet), min_size=1, max_size=5)


@settings(max_examples=60, deadline=None)
@given(_stream_strategy())
def test_valid_packets_among_garbage_all_come_out_at_every_split(chunks: list) -> None:
    stream = b"".join(g + frame(p) for g, (_, p) in chunks)
    expected = [items for _, (items, _) in chunks]
    for split in range(len(stream) + 1):
        parser = k.Parser()
        got = parser.feed(stream[:split]) + parser.feed(stream[split:])
        assert got == expected, split


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(max_size=64), max_size=8), st.lists(FEEDBACK_VALUES, min_size=1, max_size=2))
def test_any_bytes_never_raise_and_parsing_recovers(chunks: list[bytes], items: list) -> None:
    parser = k.Parser()
    for chunk in chunks:
        for packet in parser.feed(chunk):
            assert isinstance(packet, list)
    # Whatever came before, after enough filler for any false frame to fail, a real packet
    # comes through (a false header can only hold the parser for 259 bytes).
    got = parser.feed(b"\x00" * 260 + feedback_packet(*items))
    assert got and got[-1] == items


def test_header_search_slides_one_byte_so_aa_aa_55_syncs() -> None:
    basic = k.BasicSensorData(1, 0, 0, 0, 10, 20, 0, 0, 0, 0, 160, 0)
    parser = k.Parser()
    assert parser.feed(b"\xaa" + feedback_packet(basic)) == [[basic]]
    assert parser.stats.bytes_skipped == 1


def test_bad_checksum_is_dropped_and_counted_and_the_next_packet_survives() -> None:
    good = feedback_packet(k.Current(5, 6))
    bad = bytearray(good)
    bad[-1] ^= 0xFF
    parser = k.Parser()
    assert parser.feed(bytes(bad) + good) == [[k.Current(5, 6)]]
    assert parser.stats.checksum_errors == 1


def test_unknown_and_malformed_sub_payloads_are_skipped_by_length_and_counted() -> None:
    payload = (sub_payload(99, b"\x01\x02\x03")  # unknown id
               + sub_payload(k.Current.ID, b"\x01")  # Current with the wrong length
               + sub_payload(k.DockingIR.ID, b"\x01\x02\x03"))
    parser = k.Parser()
    assert parser.feed(frame(payload)) == [[k.DockingIR(1, 2, 3)]]
    assert parser.stats.unknown_subpayloads == 1
    assert parser.stats.malformed_subpayloads == 1


def test_sub_payload_overrunning_the_packet_is_counted() -> None:
    parser = k.Parser()
    assert parser.feed(frame(bytes([k.DockingIR.ID, 9, 1, 2]))) == [[]]
    assert parser.stats.overrun_packets == 1


def test_old_two_byte_versions_are_read() -> None:
    parser = k.Parser()
    (packet,) = parser.feed(frame(sub_payload(k.FirmwareVersion.ID, bytes([2, 1]))))
    assert str(packet[0]) == "1.2.0"


@pytest.mark.parametrize(("v", "w", "expected"), [
    (0.2, 0.0, (200, 0)),  # pure translation
    (0.0, 1.0, (115, 1)),  # spin: 1000 * b * w / 2
    (0.0, -1.0, (-115, 1)),
    (0.2, 0.5, (int(round((400 + 115) * 0.5)), 400)),  # arc to the left: outer wheel speed
    (0.2, -0.5, (int(round((-400 - 115) * -0.5)), -400)),
])
def test_velocity_to_speed_radius_follows_the_vendor_rules(v: float, w: float, expected: tuple) -> None:
    assert k.velocity_to_speed_radius(v, w) == expected


@settings(max_examples=300, deadline=None)
@given(st.floats(-0.7, 0.7), st.floats(-3.0, 3.0))
def test_speed_radius_inverts_back_to_the_velocity(v: float, w: float) -> None:
    speed, radius = k.velocity_to_speed_radius(v, w)
    back_v, back_w = k.speed_radius_to_velocity(speed, radius)
    if radius == 1:  # spin in place: only the rotation is kept (an arc of under 1.5 mm rounds
        # to radius 1 too, as in the vendor's code, so allow for the outer-wheel speed it sent)
        assert back_v == 0 and back_w == pytest.approx(w, rel=0.02, abs=0.01)
    elif radius == 0:
        assert back_v == pytest.approx(v, abs=0.001) and back_w == 0
    else:
        assert back_v == pytest.approx(v, abs=0.005) and back_w == pytest.approx(w, abs=0.05)


def test_non_finite_velocity_is_refused() -> None:
    with pytest.raises(ValueError, match="finite"):
        k.velocity_to_speed_radius(math.nan, 0.0)
