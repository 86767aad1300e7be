"""The CANopen base driver (two CiA 402 wheel drives) as its own process, with emulated drives."""

from __future__ import annotations

import math
import time
import uuid
from pathlib import Path

import pytest
from waiting import publish_for

from drivers.locobot.base_canopen import DifferentialDrive
from firmware_bridge.bus.messages import LinkState, VelocityCommand
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

pytestmark = pytest.mark.integration


def test_differential_drive_kinematics_round_trip() -> None:
    drive = DifferentialDrive(wheel_radius=0.05, track=0.3)
    left, right = drive.wheel_speeds(0.2, 1.0)
    assert (left, right) == pytest.approx(((0.2 - 0.15) / 0.05, (0.2 + 0.15) / 0.05))
    drive.update(0.0, 0.0)
    x, y, theta = drive.update(left * 0.5, right * 0.5)  # half a second
    assert theta == pytest.approx(0.5) and math.hypot(x, y) == pytest.approx(0.1, rel=0.02)


def test_canopen_base_drives_and_stops_on_silence(tmp_path: Path, start_driver, profile) -> None:
    config = tmp_path / "can.toml"
    config.write_text(f'[emulator]\nenabled = true\n[base]\ntype = "canopen"\ninterface = "virtual"\n'
                      f'channel = "test-{uuid.uuid4().hex[:8]}"\n')
    driver = start_driver("base", config)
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
