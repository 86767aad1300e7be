"""LoCoBot arm variants: servo ids, models, joint limits, sleep poses and bus watchdog time.

locobot_wx250s is from the reference (Interbotix interbotix_ros_rovers). locobot_wx200 follows
the Interbotix WidowX 200 (all XL430-W250, one shoulder shadow): UNVERIFIED on hardware here,
so its limits are kept inside the wx250s ones where they differ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_bridge.protocols.dynamixel.control_table import (
    BUS_WATCHDOG_MAX_UNITS,
    BUS_WATCHDOG_UNIT_S,
    ServoModel,
)

XM, XL, XL2 = ServoModel.XM430_W350, ServoModel.XL430_W250, ServoModel.XL430_2_W250


@dataclass(frozen=True)
class JointSpec:
    name: str
    servo_id: int
    model: ServoModel
    min_rad: float
    max_rad: float
    sleep_rad: float = 0.0
    #: Servos that follow this one (Secondary ID = servo_id), each with its own id and model.
    shadow_ids: tuple[int, ...] = ()
    #: Drive Mode bit 0: the servo turns the other way (tilt and wrist angle on the LoCoBot).
    reverse: bool = False
    #: Arm joints use a time-based profile; the pan/tilt head a velocity-based one.
    time_based_profile: bool = True

    def within_limits(self, radians: float) -> bool:
        return self.min_rad <= radians <= self.max_rad


@dataclass(frozen=True)
class ArmDescription:
    name: str
    joints: tuple[JointSpec, ...]
    #: The servos' Bus Watchdog (address 98): they stop by themselves this long after the last
    #: instruction packet, so a dead driver leaves no arm moving. 30 of the default 100-Hz read
    #: periods: a driver stalled by a busy host (2 cores running the twin and the agent) for a
    #: few cycles must not stop the arm, and 0.3 s is within the base's 0.5-s watchdog.
    bus_watchdog_ms: int = 300

    def joint(self, name: str) -> JointSpec:
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise KeyError(name)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def servos(self) -> dict[int, tuple[str, ServoModel]]:
        """Every servo on the bus by id, shadows included, with its name ("shoulder", "shoulder
        shadow") and model: what the arm driver and `ease doctor` expect to answer."""
        servos = {j.servo_id: (j.name, j.model) for j in self.joints}
        servos.update({s: (f"{j.name} shadow", j.model) for j in self.joints for s in j.shadow_ids})
        return dict(sorted(servos.items()))

    @property
    def all_servo_ids(self) -> list[int]:
        return list(self.servos)


_ALMOST_PI = math.radians(179.0)
_PAN = math.radians(90.0)
_TILT_MIN, _TILT_MAX = math.radians(-90.0), math.radians(75.0)

LOCOBOT_WX250S = ArmDescription("locobot_wx250s", (
    JointSpec("waist", 1, XM, -_ALMOST_PI, _ALMOST_PI),
    JointSpec("shoulder", 2, XM, math.radians(-108), math.radians(114), -1.1, shadow_ids=(3,)),
    JointSpec("elbow", 4, XM, math.radians(-123), math.radians(92), 1.55, shadow_ids=(5,)),
    JointSpec("forearm_roll", 6, XM, -_ALMOST_PI, _ALMOST_PI),
    JointSpec("wrist_angle", 7, XM, math.radians(-100), math.radians(123), 0.5, reverse=True),
    JointSpec("wrist_rotate", 8, XL, -_ALMOST_PI, _ALMOST_PI),
    JointSpec("gripper", 9, XL, -_ALMOST_PI, _ALMOST_PI),
    JointSpec("pan", 10, XL2, -_PAN, _PAN, time_based_profile=False),
    JointSpec("tilt", 11, XL2, _TILT_MIN, _TILT_MAX, reverse=True, time_based_profile=False),
))

LOCOBOT_WX200 = ArmDescription("locobot_wx200", (
    JointSpec("waist", 1, XL, -_ALMOST_PI, _ALMOST_PI),
    JointSpec("shoulder", 2, XL, math.radians(-108), math.radians(113), -1.1, shadow_ids=(3,)),
    JointSpec("elbow", 4, XL, math.radians(-108), math.radians(92), 1.55),
    JointSpec("wrist_angle", 5, XL, math.radians(-100), math.radians(123), 0.5, reverse=True),
    JointSpec("wrist_rotate", 6, XL, -_ALMOST_PI, _ALMOST_PI),
    JointSpec("gripper", 7, XL, -_ALMOST_PI, _ALMOST_PI),
    JointSpec("pan", 8, XL2, -_PAN, _PAN, time_based_profile=False),
    JointSpec("tilt", 9, XL2, _TILT_MIN, _TILT_MAX, reverse=True, time_based_profile=False),
))

ARMS = {m.name: m for m in (LOCOBOT_WX250S, LOCOBOT_WX200)}

#: The LoCoBot's camera, a RealSense D435 on the pan/tilt head: its colour stream's field of view.
#: The twin renders with it and the agent's steering turns image columns into bearings with it.
D435_HFOV_DEG = 69.0
#: Floor to the D435's optical centre with the head level (the twin's mast is built to it; a
#: test holds them together). With it the agent's focus steering turns an image row into a
#: distance along the floor.
D435_HEIGHT_M = 0.634

#: The Bus Watchdog is never shorter than this many read periods: one late read must not stop
#: the arm.
WATCHDOG_MIN_PERIODS = 5


def bus_watchdog_units(arm: ArmDescription, rate_hz: float) -> int:
    """The Bus Watchdog value (20-ms units) for `arm` read at `rate_hz`: its description's time,
    at least WATCHDOG_MIN_PERIODS read periods, at most what the item holds (2.54 s: still 2.5
    periods at the slowest rate a config allows, 1 Hz)."""
    wanted_ms = max(arm.bus_watchdog_ms, math.ceil(WATCHDOG_MIN_PERIODS * 1000.0 / rate_hz))
    unit_ms = round(BUS_WATCHDOG_UNIT_S * 1000)
    return min(BUS_WATCHDOG_MAX_UNITS, -(-wanted_ms // unit_ms))


class JointCommandError(ValueError):
    """A joint command that cannot be executed; nothing was sent."""


def check_joint_command(
    arm: ArmDescription, names: tuple[str, ...], positions: tuple[float, ...]
) -> dict[JointSpec, float]:
    """Goal angle per joint, or JointCommandError naming the joint, the value and the limit.

    One bad joint refuses the whole command: a half-executed arm motion is worse than none.
    """
    goals: dict[JointSpec, float] = {}
    for name, value in zip(names, positions, strict=True):
        try:
            joint = arm.joint(name)
        except KeyError:
            known = ", ".join(arm.names)
            raise JointCommandError(f"unknown joint {name!r}; {arm.name} has {known}") from None
        if not joint.within_limits(value):
            raise JointCommandError(f"{name} = {value:.3f} rad is outside its limits "
                                    f"[{joint.min_rad:.3f}, {joint.max_rad:.3f}] rad")
        goals[joint] = value
    return goals
