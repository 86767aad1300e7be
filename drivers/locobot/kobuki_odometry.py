"""The Kobuki's odometry: wheel travel from its 16-bit encoder ticks and time from its wrapping
millisecond stamp, heading from the gyro, integrated by the one differential drive."""

from __future__ import annotations

from dataclasses import dataclass

from firmware_bridge.protocols import kobuki as k
from firmware_bridge.protocols.kobuki.kinematics import RADIANS_PER_TICK
from robot_core.differential_drive import KOBUKI_WHEELS, DifferentialDrive, wrap_angle


@dataclass(frozen=True)
class Pose:
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    linear: float = 0.0
    angular: float = 0.0


class KobukiOdometry:
    """The heading is the gyro angle offset by its first reading, as the vendor's ROS layer does;
    without a gyro reading it is integrated from the wheels."""

    def __init__(self) -> None:
        self._drive = DifferentialDrive(KOBUKI_WHEELS)
        self._last: k.BasicSensorData | None = None
        self._gyro_offset: float | None = None
        self.pose = Pose()

    def update(self, basic: k.BasicSensorData, gyro_angle_rad: float | None = None) -> Pose:
        if gyro_angle_rad is not None and self._gyro_offset is None:
            self._gyro_offset = gyro_angle_rad
        last, self._last = self._last, basic
        if last is None:
            return self.pose
        radius = KOBUKI_WHEELS.radius
        left = radius * RADIANS_PER_TICK * k.tick_delta(basic.left_encoder, last.left_encoder)
        right = radius * RADIANS_PER_TICK * k.tick_delta(basic.right_encoder, last.right_encoder)
        heading = wrap_angle(gyro_angle_rad - self._gyro_offset) if (
            gyro_angle_rad is not None and self._gyro_offset is not None) else None
        old = self.pose
        x, y, theta = self._drive.advance(left, right, heading)
        dt = ((basic.timestamp_ms - last.timestamp_ms) & 0xFFFF) / 1000.0
        distance = KOBUKI_WHEELS.body_velocity(left, right)[0]
        turned = wrap_angle(theta - old.theta)
        self.pose = Pose(x=x, y=y, theta=theta,
                         linear=distance / dt if dt > 0 else old.linear,
                         angular=turned / dt if dt > 0 else old.angular)
        return self.pose
