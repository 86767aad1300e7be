"""The Kobuki's odometry: ticks and the firmware's stamp across their 16-bit wraparound, the gyro's
heading offset by its first reading, the wheels' turn without one."""

from __future__ import annotations

import pytest

from drivers.locobot.kobuki_odometry import KobukiOdometry
from firmware_bridge.protocols import kobuki as k
from firmware_bridge.protocols.kobuki.kinematics import RADIANS_PER_TICK, WHEEL_RADIUS_M


def _basic(t: int, left: int, right: int) -> k.BasicSensorData:
    return k.BasicSensorData(t & 0xFFFF, 0, 0, 0, left & 0xFFFF, right & 0xFFFF, 0, 0, 0, 0, 160, 0)


def test_odometry_straight_line_across_encoder_and_timestamp_wraparound() -> None:
    odometry = KobukiOdometry()
    ticks_per_step = 234  # about 0.02 m per 20 ms step: 1 m/s
    t0, e0 = 65_000, 65_400  # both counters wrap during the run
    for step in range(101):
        pose = odometry.update(_basic(t0 + 20 * step, e0 + ticks_per_step * step,
                                      e0 + ticks_per_step * step))
    distance = 100 * ticks_per_step * RADIANS_PER_TICK * WHEEL_RADIUS_M
    assert pose.x == pytest.approx(distance, rel=1e-9)
    assert pose.y == pytest.approx(0.0, abs=1e-12) and pose.theta == 0.0
    assert pose.linear == pytest.approx(distance / 2.0, rel=1e-6)


def test_odometry_takes_its_heading_from_the_gyro_offset_by_the_first_reading() -> None:
    odometry = KobukiOdometry()
    odometry.update(_basic(0, 0, 0), gyro_angle_rad=1.0)
    pose = odometry.update(_basic(20, 100, 100), gyro_angle_rad=1.5)
    assert pose.theta == pytest.approx(0.5)
    assert pose.angular == pytest.approx(0.5 / 0.02)


def test_odometry_without_gyro_integrates_the_wheels() -> None:
    odometry = KobukiOdometry()
    odometry.update(_basic(0, 0, 0))
    pose = odometry.update(_basic(20, -50, 50))
    expected = 0.035 * (2 * 50 * RADIANS_PER_TICK) / 0.23
    assert pose.theta == pytest.approx(expected) and pose.x == pytest.approx(0.0, abs=1e-12)
