"""Kobuki motion: (v, w) to the firmware's (speed, radius) and back, wheel speeds, odometry."""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_bridge.protocols.kobuki.feedback import BasicSensorData

WHEEL_RADIUS_M = 0.035
WHEELBASE_M = 0.23
RADIANS_PER_TICK = 0.002436916871  # wheel rotation per tick
MAX_LINEAR_M_S = 0.70
MAX_ANGULAR_RAD_S = math.radians(180.0)
_EPSILON = 1e-4


def _clamp_int16(value: float) -> int:
    return max(-32768, min(32767, int(round(value))))


def velocity_to_speed_radius(v: float, w: float) -> tuple[int, int]:
    """Body velocity (m/s, rad/s) to Base Control's (speed mm/s, radius mm), as the vendor does."""
    if not (math.isfinite(v) and math.isfinite(w)):
        raise ValueError(f"velocity must be finite, got v={v} w={w}")
    half_base_mm = 1000.0 * WHEELBASE_M / 2.0
    if abs(w) < _EPSILON:
        return _clamp_int16(1000.0 * v), 0
    radius = 1000.0 * v / w
    if abs(v) < _EPSILON or abs(radius) <= 1.0:
        return _clamp_int16(half_base_mm * w), 1  # spin in place; the sign rides in speed
    speed = (radius + half_base_mm) * w if radius > 0 else (radius - half_base_mm) * w
    return _clamp_int16(speed), _clamp_int16(radius)


def speed_radius_to_wheels(speed: int, radius: int) -> tuple[float, float]:
    """What the firmware does with Base Control: left and right wheel speeds in m/s."""
    half_base_mm = 1000.0 * WHEELBASE_M / 2.0
    if radius == 0:
        return speed / 1000.0, speed / 1000.0
    if radius == 1:
        return -speed / 1000.0, speed / 1000.0
    # `speed` is the outer wheel's; the arc's centre is on the left for a positive radius.
    w = speed / (radius + math.copysign(half_base_mm, radius))
    return w * (radius - half_base_mm) / 1000.0, w * (radius + half_base_mm) / 1000.0


def wheels_to_velocity(left: float, right: float) -> tuple[float, float]:
    return (left + right) / 2.0, (right - left) / WHEELBASE_M


def velocity_to_wheels(linear: float, angular: float) -> tuple[float, float]:
    """Body velocity (m/s, rad/s) to (left, right) wheel speeds in m/s; inverse of the above."""
    half = angular * WHEELBASE_M / 2.0
    return linear - half, linear + half


def speed_radius_to_velocity(speed: int, radius: int) -> tuple[float, float]:
    """Inverse of `velocity_to_speed_radius` (up to its rounding)."""
    return wheels_to_velocity(*speed_radius_to_wheels(speed, radius))


def tick_delta(current: int, last: int) -> int:
    """Signed change of a 16-bit counter that wraps."""
    delta = (current - last) & 0xFFFF
    return delta - 0x10000 if delta >= 0x8000 else delta


@dataclass(frozen=True)
class Pose:
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    linear: float = 0.0
    angular: float = 0.0


class Odometry:
    """Pose from encoder ticks and the firmware's wrapping timestamp, heading from the gyro.

    The heading is the gyro angle offset by its first reading, as the vendor's ROS layer does;
    without a gyro reading it is integrated from the wheels.
    """

    def __init__(self) -> None:
        self._last: BasicSensorData | None = None
        self._gyro_offset: float | None = None
        self.pose = Pose()

    def update(self, basic: BasicSensorData, gyro_angle_rad: float | None = None) -> Pose:
        if gyro_angle_rad is not None and self._gyro_offset is None:
            self._gyro_offset = gyro_angle_rad
        last, self._last = self._last, basic
        if last is None:
            if gyro_angle_rad is not None:
                self.pose = Pose(self.pose.x, self.pose.y, 0.0)
            return self.pose
        left = RADIANS_PER_TICK * tick_delta(basic.left_encoder, last.left_encoder)
        right = RADIANS_PER_TICK * tick_delta(basic.right_encoder, last.right_encoder)
        ds = WHEEL_RADIUS_M * (left + right) / 2.0
        d_theta_wheels = WHEEL_RADIUS_M * (right - left) / WHEELBASE_M
        dt = ((basic.timestamp_ms - last.timestamp_ms) & 0xFFFF) / 1000.0
        old = self.pose
        if gyro_angle_rad is not None and self._gyro_offset is not None:
            theta = _wrap(gyro_angle_rad - self._gyro_offset)
            d_theta = _wrap(theta - old.theta)
        else:
            d_theta = d_theta_wheels
            theta = _wrap(old.theta + d_theta)
        heading = old.theta + d_theta / 2.0  # midpoint rule along the arc
        self.pose = Pose(
            x=old.x + ds * math.cos(heading),
            y=old.y + ds * math.sin(heading),
            theta=theta,
            linear=ds / dt if dt > 0 else old.linear,
            angular=d_theta / dt if dt > 0 else old.angular,
        )
        return self.pose


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))
