"""From a bearing and a distance to one of the seven primitives: a PID pair, with the (v, w) it
asks for turned into the nearest primitive. The baselines steer with it on the twin's truth, a
tracked box or a detection (`evaluation/baselines.py`); the EASE controller can steer with it on
its own focus point u_t (`ControllerConfig.steer = "focus"`), which needs no label."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from firmware_bridge.bus.topics import FRAME_S
from robot_core.description import D435_HEIGHT_M, D435_HFOV_DEG
from sim_twin.task.primitives import PRIMITIVES, Primitive
from sim_twin.task.tracking import EXPECTED_DISTANCE_M  # d*: the distance the reward asks for


@dataclass(frozen=True)
class PidGains:
    kp: float
    ki: float = 0.0
    kd: float = 0.0


@dataclass(frozen=True)
class PidConfig:
    turn: PidGains = field(default_factory=lambda: PidGains(kp=2.0, kd=0.2))  # rad/s per rad of bearing
    advance: PidGains = field(default_factory=lambda: PidGains(kp=0.6))  # m/s per m beyond d*
    dt: float = FRAME_S
    #: Advance only with the target within this of the optical axis; turn in place otherwise.
    advance_within_deg: float = 20.0


class Pid:
    def __init__(self, gains: PidGains, dt: float) -> None:
        self.gains, self.dt = gains, dt
        self.reset()

    def reset(self) -> None:
        self._integral, self._last = 0.0, None

    def __call__(self, error: float) -> float:
        self._integral += error * self.dt
        derivative = 0.0 if self._last is None else (error - self._last) / self.dt
        self._last = error
        return self.gains.kp * error + self.gains.ki * self._integral + self.gains.kd * derivative


def nearest_primitive(linear: float, angular: float, primitives: tuple[Primitive, ...] = PRIMITIVES) -> int:
    """The primitive closest to (linear, angular), each axis scaled by its largest primitive speed."""
    v_max = max(abs(p.linear) for p in primitives) or 1.0
    w_max = max(abs(p.angular) for p in primitives) or 1.0
    distances = [math.hypot((p.linear - linear) / v_max, (p.angular - angular) / w_max) for p in primitives]
    return int(np.argmin(distances))


def focal_px(width: int) -> float:
    """The camera's focal length in pixels for an image `width` pixels wide: the twin renders the
    D435's horizontal field of view across the width, with square pixels."""
    return width / 2 / math.tan(math.radians(D435_HFOV_DEG) / 2)


def bearing_of(x: float, width: int) -> float:
    """The bearing (rad, left positive) of image column `x` through a pinhole camera."""
    return math.atan2(width / 2 - x, focal_px(width))


#: Where the error map's peak sits on a person, above the floor: the chest of an adult, where the
#: arms swing and the body turns (a prior on people, not a measurement of the twin's).
ATTENDED_HEIGHT_M = 1.2
#: The range a focus row is read as: beyond these the row says only "far" or "near".
FOCUS_RANGE_M = (0.5, 6.0)


def distance_of(y: float, width: int, height: int) -> float:
    """How far along the floor a person is whose focus point is at image row `y`, through the
    level pinhole camera at the D435's height, taking the point to be at ATTENDED_HEIGHT_M: the
    nearer the person, the higher in the image their chest. Clamped to FOCUS_RANGE_M (at or
    below the horizon the row says only "far")."""
    near, far = FOCUS_RANGE_M
    above = math.atan2(height / 2 - y, focal_px(width))
    rise = ATTENDED_HEIGHT_M - D435_HEIGHT_M
    if above <= math.atan2(rise, far):
        return far
    return max(rise / math.tan(above), near)


class Steering:
    """A PID pair from (bearing, distance) to the index of a primitive among `primitives`."""

    def __init__(self, config: PidConfig | None = None,
                 primitives: tuple[Primitive, ...] = PRIMITIVES) -> None:
        self.config = config or PidConfig()
        self.primitives = primitives
        self._turn = Pid(self.config.turn, self.config.dt)
        self._advance = Pid(self.config.advance, self.config.dt)

    def reset(self) -> None:
        self._turn.reset()
        self._advance.reset()

    def steer(self, bearing: float, distance: float, bumper: bool = False) -> int:
        """Turn first: no advance while the target is more than `advance_within_deg` off the axis
        (driving an arc towards a person far to the side drove the robot into furniture, where
        it stuck and lost them); with the bumper pressed, back away instead."""
        advance = self._advance(distance - EXPECTED_DISTANCE_M)
        turn = self._turn(bearing)
        if abs(bearing) > math.radians(self.config.advance_within_deg):
            advance = 0.0
        if bumper:
            advance = min(advance, -1.0)
        return nearest_primitive(advance, turn, self.primitives)
