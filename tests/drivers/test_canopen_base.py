"""The CANopen base driver (two CiA 402 wheel drives) as its own process, with emulated drives."""

from __future__ import annotations

import math
import statistics
import time
import uuid
from pathlib import Path

import pytest
from drive_configs import canopen_config
from waiting import publish_for, wait_for

from drivers.locobot import failsafe
from drivers.locobot.config import CanopenBaseConfig
from emulators.virtual_cia402 import VirtualDriveBus
from firmware_bridge.bus.messages import LinkState, VelocityCommand
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic
from firmware_bridge.links.can import CanConfig, open_network
from firmware_bridge.protocols import cia402
from robot_core.differential_drive import DifferentialDrive, WheelGeometry

pytestmark = pytest.mark.integration


def test_differential_drive_kinematics_round_trip() -> None:
    drive = DifferentialDrive(WheelGeometry(radius=0.05, track=0.3))
    left, right = drive.geometry.wheel_rates(0.2, 1.0)
    assert (left, right) == pytest.approx(((0.2 - 0.15) / 0.05, (0.2 + 0.15) / 0.05))
    drive.update(0.0, 0.0)
    x, y, theta = drive.update(left * 0.5, right * 0.5)  # half a second
    assert theta == pytest.approx(0.5) and math.hypot(x, y) == pytest.approx(0.1, rel=0.02)


def test_canopen_base_drives_and_stops_on_silence(tmp_path: Path, start_driver, profile) -> None:
    driver = start_driver("base", canopen_config(tmp_path))
    with Node("operator", profile=profile) as node:
        status = node.subscribe(Topic.BASE_STATUS, newest_only=True)
        odometry = node.subscribe(Topic.BASE_ODOMETRY, newest_only=True)
        first = status.recv(timeout=30)
        assert first is not None and first.message.link is LinkState.ALIVE, driver.stderr_text()
        commands = node.publisher(Topic.BASE_CMD_VEL)
        publish_for(commands, VelocityCommand(linear_x=0.2, angular_z=0.0), 2.5)
        moving = odometry.recv(timeout=2).message
        assert moving.linear_x == pytest.approx(0.2, abs=0.03) and moving.x > 0.2
        assert abs(moving.y) < 0.01 and abs(moving.theta) < 0.02  # both wheels alike: straight
        time.sleep(1.5)  # silence: the watchdog stops it
        stopped = odometry.recv(timeout=2).message
        assert abs(stopped.linear_x) < 0.01


def _left_running(channel: str, rad_s: float) -> None:
    """What a base driver killed at speed leaves: both drives enabled at its last target, and
    its end of the bus gone (the kernel closed the dead process's socket)."""
    network = open_network(CanConfig(interface="virtual", channel=channel))
    for node_id in (1, 2):
        drive = cia402.WheelDrive(network, cia402.WheelDriveConfig(node_id))
        drive.enable()
        drive.set_velocity(rad_s)
    network.disconnect()


def test_the_supervisors_quick_stop_stops_drives_a_dead_driver_left_running() -> None:
    """`ease drive` runs this when the CANopen base driver dies (failsafe.stop_base). In-process:
    python-can's virtual channel reaches only within one process, so only here can the sender
    and the emulated drives share one; `test_ease_drive.py` kills the real process."""
    channel = f"test-{uuid.uuid4().hex[:8]}"
    config = CanopenBaseConfig(interface="virtual", channel=channel)
    speed = 0.3 / config.wheel_radius  # 0.3 m/s
    counts_per_s = speed * config.counts_per_revolution / (2 * math.pi)
    accepted, standstill = [], []
    with VirtualDriveBus(channel, (1, 2)) as virtual:
        motions = [virtual.drives[n].motion for n in (1, 2)]
        for _ in range(5):
            _left_running(channel, speed)
            assert wait_for(lambda: all(abs(m.velocity - counts_per_s) < 1 for m in motions), 2.0)
            time.sleep(0.2)
            assert all(abs(m.velocity - counts_per_s) < 1 for m in motions)  # nobody stops them
            started = time.monotonic()
            said = failsafe.stop_base(config)
            accepted.append(time.monotonic() - started)
            assert wait_for(lambda: all(m.velocity == 0.0 for m in motions), 0.5, poll=0.001), said
            standstill.append(time.monotonic() - started)
            assert "quick stop sent to wheel drives 1 and 2 on virtual" in said
            assert "1 accepted, 2 accepted" in said, said
            assert all(d.state == "QUICK STOP ACTIVE" for d in virtual.drives.values())
    print(f"quick stop accepted by both drives {1000 * statistics.median(accepted):.1f} ms after "
          f"the call, both at standstill {1000 * statistics.median(standstill):.0f} ms after it "
          "(median of 5; the emulated drives brake at 40,000 counts/s^2)")


def test_a_quick_stop_that_cannot_be_sent_says_why() -> None:
    said = failsafe.stop_base(CanopenBaseConfig(interface="socketcan", channel="can9"))
    assert said.startswith("could not send the quick stop") and "ip link set can9 up" in said
