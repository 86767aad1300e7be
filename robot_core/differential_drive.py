"""The one differential drive: body velocity to wheel speeds and back, and odometry, for any
wheel geometry. The Kobuki base, the CANopen base, the twin, its environments and the emulated
firmware all use this; the Kobuki's own geometry is `KOBUKI_WHEELS`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_bridge.protocols.kobuki.kinematics import WHEEL_RADIUS_M, WHEELBASE_M


@dataclass(frozen=True)
class WheelGeometry:
    radius: float  # m, of each driven wheel
    track: float  # m, between the two wheels' contact points

    def __post_init__(self) -> None:
        if not (self.radius > 0 and self.track > 0):
            raise ValueError(f"wheel radius and track must be positive, got {self.radius}, {self.track}")

    def rim_speeds(self, linear: float, angular: float) -> tuple[float, float]:
        """Body velocity (m/s, rad/s) to (left, right) wheel speeds at the rim, m/s."""
        half = angular * self.track / 2.0
        return linear - half, linear + half

    def body_velocity(self, left: float, right: float) -> tuple[float, float]:
        """(left, right) rim speeds (m/s) to body velocity (m/s, rad/s); the inverse of the above."""
        return (left + right) / 2.0, (right - left) / self.track

    def wheel_rates(self, linear: float, angular: float) -> tuple[float, float]:
        """Body velocity to (left, right) wheel rotation rates, rad/s."""
        left, right = self.rim_speeds(linear, angular)
        return left / self.radius, right / self.radius

    def body_velocity_of_rates(self, left_rad_s: float, right_rad_s: float) -> tuple[float, float]:
        return self.body_velocity(left_rad_s * self.radius, right_rad_s * self.radius)


#: The Kobuki's wheels, as its firmware computes with them (its Base Control's radius is about
#: this wheelbase).
KOBUKI_WHEELS = WheelGeometry(radius=WHEEL_RADIUS_M, track=WHEELBASE_M)


def wrap_angle(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class DifferentialDrive:
    """Odometry of a differential drive: a pose integrated along arcs (midpoint rule)."""

    def __init__(self, geometry: WheelGeometry) -> None:
        self.geometry = geometry
        self.x = self.y = self.theta = 0.0
        self._last_angles: tuple[float, float] | None = None

    def advance(self, left_m: float, right_m: float,
                heading: float | None = None) -> tuple[float, float, float]:
        """Move by the distances each wheel rolled (m). With `heading` (a gyro's, rad) the turn is
        the heading's change, not the wheels': wheels slip, a gyro does not. Returns the pose."""
        ds, d_theta = self.geometry.body_velocity(left_m, right_m)
        if heading is not None:
            d_theta = wrap_angle(heading - self.theta)
        mid = self.theta + d_theta / 2.0
        self.x += ds * math.cos(mid)
        self.y += ds * math.sin(mid)
        self.theta = wrap_angle(self.theta + d_theta)
        return self.x, self.y, self.theta

    def update(self, left_rad: float, right_rad: float) -> tuple[float, float, float]:
        """Integrate from the wheels' absolute angles (rad); returns (x, y, theta)."""
        if self._last_angles is not None:
            radius = self.geometry.radius
            last_left, last_right = self._last_angles
            self.advance((left_rad - last_left) * radius, (right_rad - last_right) * radius)
        self._last_angles = (left_rad, right_rad)
        return self.x, self.y, self.theta
