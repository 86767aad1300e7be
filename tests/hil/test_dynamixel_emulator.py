"""The Dynamixel bus client against the virtual bus over a real pty at 1 Mbps."""

from __future__ import annotations

import struct
import time

import pytest
from waiting import wait_for

from emulators.virtual_dynamixel import (
    LOCOBOT_WX250S_SERVOS,
    Fault,
    KinematicJoint,
    ServoSpec,
    VirtualDynamixelBus,
)
from firmware_bridge.links.serial import SerialConfig, SerialLink
from firmware_bridge.protocols import dynamixel as d
from firmware_bridge.protocols.dynamixel.control_table import ServoModel

ANSWERING = [s.id for s in LOCOBOT_WX250S_SERVOS if s.secondary_id == 255]


@pytest.fixture
def locobot():
    with VirtualDynamixelBus(LOCOBOT_WX250S_SERVOS) as virtual:
        link = SerialLink(SerialConfig(virtual.path, baud=1_000_000)).open()
        yield virtual, d.DynamixelBus(link, latency_timer_ms=4.0)
        link.close()


def _u32(value: int) -> bytes:
    return struct.pack("<i", value)


def test_sync_read_of_eleven_servos_returns_their_positions() -> None:
    specs = tuple(ServoSpec(i, ServoModel.XM430_W350) for i in range(1, 12))
    with VirtualDynamixelBus(specs) as virtual:
        for i, servo in enumerate(virtual.servos):
            servo.body = KinematicJoint(1000 + 100 * i)  # where each joint happens to stand
        with SerialLink(SerialConfig(virtual.path, baud=1_000_000)) as link:
            positions = d.DynamixelBus(link).sync_read(132, 4, range(1, 12))
    assert {i: struct.unpack("<i", v)[0] for i, v in positions.items()} == {
        i: 1000 + 100 * (i - 1) for i in range(1, 12)}


def test_the_locobot_bus_pings_and_shadows_do_not_answer_for_their_master(locobot) -> None:
    virtual, bus = locobot
    assert bus.ping(10).model_number == 1090 and bus.ping(1).firmware_version == 46
    assert sorted(bus.sync_read(132, 4, ANSWERING)) == ANSWERING
    # A shadow answers to its own id, but what is addressed to its master gets one reply only.
    assert bus.ping(3).model_number == 1020
    sent = virtual.counters.statuses_sent
    bus.write(2, 65, b"\x01")
    assert virtual.counters.statuses_sent == sent + 1
    assert virtual.servo(3).get("led") == 1


def test_shadow_follows_writes_to_its_master(locobot) -> None:
    virtual, bus = locobot
    bus.write(2, 64, b"\x01")
    bus.write(2, 116, _u32(2500))
    assert virtual.servo(3).get("torque_enable") == 1
    assert virtual.servo(3).get("goal_position") == 2500
    bus.sync_write(116, 4, {2: _u32(2200), 4: _u32(2100)})
    time.sleep(0.05)
    assert virtual.servo(3).get("goal_position") == 2200 and virtual.servo(5).get("goal_position") == 2100


def test_a_commanded_servo_moves_to_its_goal(locobot) -> None:
    virtual, bus = locobot
    bus.write(1, 112, _u32(100))  # profile velocity: 100 x 0.229 rpm, about 1560 ticks/s
    bus.write(1, 64, b"\x01")
    bus.write(1, 116, _u32(2648))
    first = struct.unpack("<i", bus.read(1, 132, 4))[0]
    time.sleep(0.6)
    last = struct.unpack("<i", bus.read(1, 132, 4))[0]
    assert 2048 <= first < 2648 and last == 2648


def test_eeprom_is_write_protected_while_torque_is_on(locobot) -> None:
    virtual, bus = locobot
    bus.write(1, 11, b"\x01")  # operating mode: allowed with torque off
    bus.write(1, 64, b"\x01")
    with pytest.raises(d.AccessError, match="servo 1: access error"):
        bus.write(1, 11, b"\x03")
    assert virtual.servo(1).get("operating_mode") == 1


def test_range_limit_length_and_read_only_errors_are_named(locobot) -> None:
    virtual, bus = locobot
    with pytest.raises(d.DataRangeError):
        bus.write(1, 11, b"\x02")  # operating mode 2 does not exist
    with pytest.raises(d.DataLimitError):
        bus.write(2, 116, _u32(100))  # below the shoulder's 819-tick limit
    with pytest.raises(d.DataLengthError):
        bus.write(1, 116, b"\x00\x08")  # half of Goal Position
    with pytest.raises(d.AccessError):
        bus.write(1, 132, _u32(0))  # Present Position is read-only
    assert bus.stats.status_errors == 4


def test_broadcast_write_gets_no_status(locobot) -> None:
    virtual, bus = locobot
    sent = virtual.counters.statuses_sent
    bus.write_no_reply(d.write_packet(d.BROADCAST_ID, 65, b"\x01"))
    time.sleep(0.1)
    assert all(s.get("led") == 1 for s in virtual.servos)
    assert virtual.counters.statuses_sent == sent


def test_registered_write_waits_for_action(locobot) -> None:
    virtual, bus = locobot
    bus.transact(d.reg_write_packet(1, 65, b"\x01"), [1], 0, "reg write")
    assert virtual.servo(1).get("led") == 0
    bus.write_no_reply(d.action_packet())
    time.sleep(0.05)
    assert virtual.servo(1).get("led") == 1


def test_bulk_read_of_different_items(locobot) -> None:
    virtual, bus = locobot
    replies = bus.bulk_read([(1, 132, 4), (10, 0, 2), (9, 146, 1)])
    assert struct.unpack("<i", replies[1])[0] == 2048
    assert struct.unpack("<H", replies[10])[0] == 1090 and replies[9][0] == 31


def test_missing_reply_is_retried_then_named(locobot) -> None:
    virtual, bus = locobot
    virtual.servo(4).inject(Fault.NO_REPLY)
    with pytest.raises(d.NoStatusPacketError, match=r"servo\(s\) \[4\].*3 tries"):
        bus.sync_read(132, 4, ANSWERING)
    assert bus.stats.retries == 2
    virtual.servo(4).inject(None)
    assert len(bus.sync_read(132, 4, ANSWERING)) == len(ANSWERING)


def test_corrupted_reply_is_dropped_by_crc_and_counted(locobot) -> None:
    virtual, bus = locobot
    virtual.servo(6).inject(Fault.CORRUPT_REPLY)
    with pytest.raises(d.NoStatusPacketError):
        bus.read(6, 132, 4)
    assert bus.parser.crc_errors >= 1


def test_hardware_error_raises_the_alert_and_reads_back_named(locobot) -> None:
    virtual, bus = locobot
    virtual.servo(7).inject(Fault.HARDWARE_ERROR)
    bus.read(7, 132, 4)
    assert 7 in bus.alerts
    assert bus.hardware_error(7) == d.HardwareError.OVERLOAD
    assert virtual.servo(7).get("torque_enable") == 0


def test_fast_sync_read_is_refused_like_old_firmware(locobot) -> None:
    virtual, bus = locobot
    with pytest.raises(d.InstructionError):
        bus.transact(d.fast_sync_read_packet(132, 4, [1]), [1], 4, "fast sync read")


# -- the Bus Watchdog (98), as the e-manual describes it --------------------------------------

WATCHDOG, TORQUE, PROFILE_VELOCITY, GOAL, PRESENT = 98, 64, 112, 116, 132


def _position(bus: d.DynamixelBus, servo_id: int) -> int:
    return struct.unpack("<i", bus.read(servo_id, PRESENT, 4))[0]


def _start_slow_move(bus: d.DynamixelBus, servo_id: int, goal: int, watchdog_units: int) -> float:
    """Torque on, the watchdog armed, a move of about a second under way; when it was sent."""
    bus.write(servo_id, PROFILE_VELOCITY, _u32(100))  # about 1560 ticks/s
    bus.write(servo_id, TORQUE, b"\x01")
    bus.write(servo_id, WATCHDOG, bytes([watchdog_units]))
    bus.write(servo_id, GOAL, _u32(goal))
    return time.monotonic()


def test_the_bus_watchdog_stops_a_silent_servo_where_it_is_and_locks_its_goals(locobot) -> None:
    virtual, bus = locobot
    last_sent = _start_slow_move(bus, 2, 2048 + 1200, watchdog_units=5)  # 100 ms; shadow 3 follows
    time.sleep(0.4)  # silence on the bus
    shoulder, shadow = virtual.servo(2), virtual.servo(3)
    # It ran out 100 ms after the last instruction, not when someone next looked.
    assert shoulder.watchdog_expired_at is not None
    assert 0.1 - 0.005 <= shoulder.watchdog_expired_at - last_sent <= 0.1 + 0.05  # a busy host reads late
    assert shadow.watchdog_expired_at == shoulder.watchdog_expired_at
    frozen = _position(bus, 2)
    assert 2048 + 100 < frozen < 2048 + 400  # about 0.1 s into a 0.8-s move, and no further
    time.sleep(0.3)
    assert _position(bus, 2) == frozen and shoulder.get("moving") == 0
    assert struct.unpack("<b", bus.read(2, WATCHDOG, 1))[0] == -1
    with pytest.raises(d.DataRangeError):
        bus.write(2, GOAL, _u32(2048))  # goals are read-only until the error is cleared
    with pytest.raises(d.DataRangeError):
        bus.write(2, 104, _u32(10))  # Goal Velocity too
    assert shoulder.get("goal_position") == 2048 + 1200 and _position(bus, 2) == frozen


def test_only_zero_clears_the_watchdog_error_and_then_the_servo_obeys_again(locobot) -> None:
    virtual, bus = locobot
    _start_slow_move(bus, 1, 2048 + 600, watchdog_units=5)
    assert wait_for(lambda: virtual.servo(1).get("bus_watchdog") == -1, 1.0)
    with pytest.raises(d.DataRangeError):
        bus.write(1, WATCHDOG, b"\x05")  # the e-manual names 0 only as what clears it
    with pytest.raises(d.DataRangeError):
        bus.write(1, WATCHDOG, b"\xff")  # and -1 is the servo's to set, never a host's
    bus.write(1, WATCHDOG, b"\x00")
    bus.write(1, GOAL, _u32(2048 - 300))  # taken again, and with the watchdog off, kept going
    time.sleep(0.5)
    assert _position(bus, 1) == 2048 - 300
    bus.write(1, WATCHDOG, b"\x05")  # re-armed: it watches again
    assert wait_for(lambda: virtual.servo(1).get("bus_watchdog") == -1, 1.0)


def test_instructions_addressed_to_a_servo_feed_its_watchdog_and_only_those(locobot) -> None:
    virtual, bus = locobot
    for servo_id in (1, 2, 4, 6):
        bus.write(servo_id, TORQUE, b"\x01")
    bus.write_no_reply(d.write_packet(d.BROADCAST_ID, WATCHDOG, b"\x05"))  # all of them, 100 ms
    bus.write(6, TORQUE, b"\x00")  # torque off: not watched
    deadline = time.monotonic() + 0.6
    while time.monotonic() < deadline:  # a driver's cyclic read of some of them, every 30 ms
        bus.sync_read(PRESENT, 4, [1, 2])
        time.sleep(0.03)
    watchdogs = {i: virtual.servo(i).get("bus_watchdog") for i in (1, 2, 3, 4, 6)}
    # 3 shadows 2, so what is addressed to 2 reaches it; 4 heard nothing; 6 has no torque.
    assert watchdogs == {1: 5, 2: 5, 3: 5, 4: -1, 6: 5}


def test_a_late_reply_to_an_earlier_instruction_is_not_taken_as_this_ones_data(locobot) -> None:
    """A write's status that arrives after its retry was answered (the servo or the line was slow)
    comes in during the next exchange: an empty status from the same servo. Taken as a read's
    reply, the arm driver unpacked 0 bytes as a joint state and crashed (seen in CI); it is
    dropped and counted, and the read gets its own reply."""
    virtual, bus = locobot
    virtual.servo(1).inject(Fault.LATE_EARLIER_REPLY)
    position = bus.read(1, 132, 4)
    assert struct.unpack("<i", position)[0] == 2048 and bus.stats.stale_replies == 1
    states = bus.sync_read(132, 4, ANSWERING)
    assert all(len(value) == 4 for value in states.values()) and bus.stats.stale_replies == 2
    replies = bus.bulk_read([(1, 132, 4), (10, 0, 2)])  # a length per servo
    assert len(replies[1]) == 4 and len(replies[10]) == 2 and bus.stats.stale_replies == 3
    assert bus.stats.retries == 0  # the real reply was there: nothing had to be asked again
    # An error status carries no data and is never taken for stale: it is raised. (With the fault
    # still on, a late empty status would come first, and for a write that is a valid reply:
    # whether the error came in the same read was up to the machine's load.)
    virtual.servo(1).inject(None)
    with pytest.raises(d.AccessError):
        bus.write(1, 0, b"\x00\x00")  # the model number is read-only
