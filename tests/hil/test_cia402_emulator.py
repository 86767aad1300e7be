"""CiA 402 wheel drives: the host side against virtual drives on a python-can virtual channel."""

from __future__ import annotations

import math
import time
import uuid

import pytest
from waiting import wait_for

from emulators.virtual_cia402 import VirtualDriveBus
from firmware_bridge.links.can import CanConfig, CanLinkError, open_bus, open_network
from firmware_bridge.protocols import cia402 as c


@pytest.fixture
def channel() -> str:
    return f"test-{uuid.uuid4().hex[:8]}"  # each test its own virtual channel


@pytest.fixture
def drives(channel: str):
    with VirtualDriveBus(channel, node_ids=(1, 2)) as virtual:
        network = open_network(CanConfig(interface="virtual", channel=channel))
        left = c.WheelDrive(network, c.WheelDriveConfig(1))
        right = c.WheelDrive(network, c.WheelDriveConfig(2))
        yield virtual, left, right
        network.disconnect()


def test_drive_reaches_operation_enabled_and_spins(drives) -> None:
    virtual, left, right = drives
    assert left.state == "SWITCH ON DISABLED"
    left.enable()
    right.enable()
    assert left.state == right.state == "OPERATION ENABLED"
    left.set_velocity(2 * math.pi)  # one revolution a second
    right.set_velocity(-math.pi)
    assert wait_for(lambda: abs(left.velocity() - 2 * math.pi) < 0.01)
    assert wait_for(lambda: abs(right.velocity() + math.pi) < 0.01)
    start = left.position()
    time.sleep(0.3)
    assert left.position() - start == pytest.approx(0.3 * 2 * math.pi, rel=0.3)
    assert right.position() < 0


def test_a_disabled_drive_does_not_move(drives) -> None:
    virtual, left, _ = drives
    left.enable()
    left.set_velocity(3.0)
    assert wait_for(lambda: left.velocity() > 2.9)
    left.disable()
    assert left.state == "SWITCH ON DISABLED"
    assert wait_for(lambda: left.velocity() == 0.0)


def test_fault_is_named_and_reset_brings_the_drive_back(drives) -> None:
    virtual, left, _ = drives
    left.enable()
    virtual.drives[1].fault(0x2310)  # continuous over-current
    assert left.state == "FAULT"
    with pytest.raises(c.DriveFaultError, match="0x2310") as info:
        left.enable()
    assert info.value.error_code == 0x2310
    assert wait_for(lambda: any(e.code == 0x2310 for e in left.node.emcy.log))
    left.reset_fault()
    left.enable()
    assert left.state == "OPERATION ENABLED"


def test_a_missing_heartbeat_is_noticed(drives) -> None:
    virtual, left, _ = drives
    assert not left.alive
    left.start_heartbeat_monitor()
    assert wait_for(lambda: left.alive)
    left.check_alive()
    virtual.drives[1].silence()
    assert wait_for(lambda: not left.alive, timeout=2.0)
    with pytest.raises(c.HeartbeatLostError, match="no heartbeat from wheel drive 1"):
        left.check_alive()


def test_a_quick_stop_brakes_both_drives_to_standstill_and_a_fresh_enable_resumes(drives, channel) -> None:
    """The stop `ease drive` sends when the base driver has died: one SDO controlword write per
    drive, all sent before any answer is awaited, on a bus of the sender's own."""
    virtual, left, right = drives
    for drive in (left, right):
        drive.enable()
        drive.set_velocity(8.0)  # about 0.28 m/s on the LoCoBot's 35-mm wheels
    assert wait_for(lambda: left.velocity() > 7.9 and right.velocity() > 7.9)
    bus = open_bus(CanConfig(interface="virtual", channel=channel))
    try:
        sent = time.monotonic()
        answers = c.send_quick_stop(bus, (1, 2, 3), answer_timeout_s=0.2)  # no drive 3 on the bus
        waited = time.monotonic() - sent
    finally:
        bus.shutdown()
    assert answers == {1: "accepted", 2: "accepted"} and waited < 0.3  # a silent drive: bounded
    assert left.state == right.state == "QUICK STOP ACTIVE"
    motions = [virtual.drives[n].motion for n in (1, 2)]
    assert wait_for(lambda: all(m.velocity == 0.0 for m in motions), 1.0)
    time.sleep(0.1)  # the target of 8 rad/s is still set, and ignored
    assert all(m.velocity == 0.0 for m in motions)
    left.enable()  # target zero first: leaving the quick stop never resumes the old speed
    assert left.state == "OPERATION ENABLED" and left.velocity() == 0.0
    left.set_velocity(2.0)
    assert wait_for(lambda: left.velocity() > 1.9)


def test_non_finite_velocity_is_refused(drives) -> None:
    _, left, _ = drives
    with pytest.raises(ValueError, match="finite"):
        left.set_velocity(math.inf)


@pytest.mark.parametrize(("interface", "reason"), [
    ("slcan", "pyserial"), ("serial", "pyserial"), ("udp_multicast", "multicast"), ("pcan_usb", "unknown"),
])
def test_interfaces_that_need_pyserial_or_leave_loopback_are_refused(interface: str, reason: str) -> None:
    with pytest.raises(CanLinkError, match=reason):
        open_bus(CanConfig(interface=interface))


def test_a_missing_socketcan_device_says_how_to_bring_it_up() -> None:
    with pytest.raises(CanLinkError, match="ip link set can9 up"):
        open_bus(CanConfig(interface="socketcan", channel="can9"))
