"""What the virtual Kobuki needs from a body: wheel speeds in; wheel angles, heading and
contact sensors out. A kinematic body backs it until the physics twin does."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from robot_core.differential_drive import KOBUKI_WHEELS, DifferentialDrive


@dataclass(frozen=True)
class KobukiReadings:
    left_wheel_rad: float  # cumulative wheel rotation
    right_wheel_rad: float
    heading_rad: float
    angular_rate_rad_s: float
    bumper: int = 0  # 0x01 right, 0x02 centre, 0x04 left
    cliff: int = 0
    wheel_drop: int = 0  # 0x01 right, 0x02 left
    battery_v: float = 16.2
    charger: int = 0
    left_current_a: float = 0.0
    right_current_a: float = 0.0


class KobukiBody(Protocol):
    def set_wheel_speeds(self, left_m_s: float, right_m_s: float) -> None: ...

    def advance(self, dt: float) -> KobukiReadings: ...


class KinematicKobuki:
    """A differential drive that does exactly what its wheels are told; contacts are set by hand."""

    def __init__(self) -> None:
        self._drive = DifferentialDrive(KOBUKI_WHEELS)
        self.left_wheel_rad = self.right_wheel_rad = 0.0
        self._left = self._right = 0.0
        self.bumper = self.cliff = self.wheel_drop = 0
        self.battery_v = 16.2

    @property
    def x(self) -> float:
        return self._drive.x

    @property
    def y(self) -> float:
        return self._drive.y

    @property
    def heading(self) -> float:
        return self._drive.theta

    def set_wheel_speeds(self, left_m_s: float, right_m_s: float) -> None:
        self._left, self._right = left_m_s, right_m_s

    def advance(self, dt: float) -> KobukiReadings:
        left, right = self._left, self._right
        if self.wheel_drop or self.cliff:
            left = right = 0.0  # a lifted or overhanging base does not travel (stays simple)
        angular = KOBUKI_WHEELS.body_velocity(left, right)[1]
        self._drive.advance(left * dt, right * dt)
        self.left_wheel_rad += left * dt / KOBUKI_WHEELS.radius
        self.right_wheel_rad += right * dt / KOBUKI_WHEELS.radius
        return KobukiReadings(
            left_wheel_rad=self.left_wheel_rad, right_wheel_rad=self.right_wheel_rad,
            heading_rad=self.heading, angular_rate_rad_s=angular, bumper=self.bumper,
            cliff=self.cliff, wheel_drop=self.wheel_drop, battery_v=self.battery_v,
            left_current_a=0.2 + abs(left), right_current_a=0.2 + abs(right),
        )
