"""The base's last word on safety, as pure logic so every rule can be tested on its own.

Whatever the agent does, the base driver runs every velocity command through this:

- hard limits on speed (clamped) and on acceleration (a ramp for ordinary commands);
- a watchdog: no valid command for `watchdog_s` means stop;
- interlocks: a pressed bumper refuses forward motion (turning and backing off stay allowed); a
  cliff or a wheel drop stops the base and refuses motion until it clears *and* a command newer
  than the clearing arrives;
- an emergency stop that latches until explicitly released, after which a fresh command is
  needed as well;
- stop on link loss, and after reconnecting only a fresh command moves the base.

Safety stops bypass the acceleration ramp: they command zero at once (the base's own wheel
controllers brake); the ramp only shapes ordinary motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TypeGuard

from firmware_bridge.bus.estop import EstopLatch
from firmware_bridge.protocols.kobuki.kinematics import MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S


def _number(value: float) -> str:
    return f"{value:.10g}"


@dataclass(frozen=True)
class Range:
    """The numbers a setting may take: finite, from `low` to `high`, `low` itself excluded when
    `low_open` (a rate or a deceleration of 0 is as bad as none). `why` names the source."""

    low: float
    high: float = math.inf
    unit: str = ""
    low_open: bool = False
    why: str = ""

    def admits(self, value: float) -> bool:
        above_low = value > self.low if self.low_open else value >= self.low
        return math.isfinite(value) and above_low and value <= self.high  # NaN fails every test

    def __str__(self) -> str:
        """As in "from 0 to 0.7 m/s", "more than 0 and at most 1 s", "more than 0 m/s^2, finite"."""
        unit = f" {self.unit}" if self.unit else ""
        if math.isinf(self.high):
            span = f"{'more than' if self.low_open else 'at least'} {_number(self.low)}{unit}, finite"
        elif self.low_open:
            span = f"more than {_number(self.low)} and at most {_number(self.high)}{unit}"
        else:
            span = f"from {_number(self.low)} to {_number(self.high)}{unit}"
        return f"{span} ({self.why})" if self.why else span


def is_real(value: object) -> TypeGuard[int | float]:
    """An int or a float; bool is an int to Python but never a number in a config."""
    return isinstance(value, int | float) and not isinstance(value, bool)


#: What each limit may be. Without these a config could switch a rule off: an infinite watchdog
#: never trips, a zero deceleration never slows the base, and NaN slips through every clamp (every
#: comparison with it is false). Hardware reference: the Kobuki's 0.70 m/s and 180 deg/s; nothing
#: is stated for a CANopen base, so the same maxima hold for it.
LIMIT_RANGES: dict[str, Range] = {
    "max_linear": Range(0.0, MAX_LINEAR_M_S, "m/s", why="the Kobuki's top speed"),
    "max_angular": Range(0.0, MAX_ANGULAR_RAD_S, "rad/s", why="the Kobuki's 180 deg/s"),
    "accel_linear": Range(0.0, unit="m/s^2", low_open=True),
    "decel_linear": Range(0.0, unit="m/s^2", low_open=True),
    "accel_angular": Range(0.0, unit="rad/s^2", low_open=True),
    "decel_angular": Range(0.0, unit="rad/s^2", low_open=True),
    # A long watchdog is as good as none: 1 s lets the base run 0.7 m blind (the vendor: 0.6 s).
    "watchdog_s": Range(0.0, 1.0, "s", low_open=True, why="a longer one lets the base run on blind"),
}


@dataclass(frozen=True)
class BaseLimits:
    """Vendor defaults of the Kobuki (kobuki_core's velocity smoother and hardware limits)."""

    max_linear: float = MAX_LINEAR_M_S
    max_angular: float = MAX_ANGULAR_RAD_S
    accel_linear: float = 0.3
    decel_linear: float = 0.36
    accel_angular: float = 3.5
    decel_angular: float = 4.2
    watchdog_s: float = 0.5

    def __post_init__(self) -> None:
        # Checked here as well as in the config loader: BaseLimits is built in code too (the twin).
        for name, allowed in LIMIT_RANGES.items():
            value = getattr(self, name)
            if not (is_real(value) and allowed.admits(value)):
                raise ValueError(f"BaseLimits {name} = {value!r}: must be a number {allowed}")


@dataclass
class SafetyCounters:
    commands: int = 0
    clamped: int = 0
    watchdog_stops: int = 0
    bumper_refusals: int = 0
    interlock_stops: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class SafeOutput:
    linear: float
    angular: float
    #: Why the output differs from the request (empty when it does not).
    reasons: tuple[str, ...] = ()


def _ramp(current: float, target: float, accel: float, decel: float, dt: float) -> float:
    """Move toward target; speeding up (away from zero) is limited by accel, slowing by decel."""
    same_direction = current == 0 or math.copysign(1, target) == math.copysign(1, current)
    speeding_up = abs(target) > abs(current) and same_direction
    limit = (accel if speeding_up else decel) * dt
    return current + max(-limit, min(limit, target - current))


@dataclass
class BaseSafety:
    limits: BaseLimits = field(default_factory=BaseLimits)
    counters: SafetyCounters = field(default_factory=SafetyCounters)

    def __post_init__(self) -> None:
        self._request = (0.0, 0.0)
        self._request_at: float | None = None
        self._output = (0.0, 0.0)
        self.estop = EstopLatch()
        self._bumper = False
        self._hazard = ""  # cliff or wheel drop, while active
        self._needs_fresh_after: float | None = None  # commands must be newer than this
        self._watchdog_tripped = False

    # -- inputs ---------------------------------------------------------------------------

    def on_command(self, linear: float, angular: float, now: float) -> None:
        if not (math.isfinite(linear) and math.isfinite(angular)):
            raise ValueError("velocity command must be finite")  # the bus refuses these first
        self.counters.commands += 1
        limited = (max(-self.limits.max_linear, min(self.limits.max_linear, linear)),
                   max(-self.limits.max_angular, min(self.limits.max_angular, angular)))
        if limited != (linear, angular):
            self.counters.clamped += 1
        self._request, self._request_at = limited, now
        self._watchdog_tripped = False

    def on_estop(self, now: float, source: str = "", reason: str = "") -> None:
        """Engage the emergency stop; it latches until released by `on_release`."""
        self.estop.engage(source, reason)

    def on_release(self, now: float, source: str = "") -> bool:
        """Release what `source` engaged (the operator: everything); whether it un-latched."""
        released = self.estop.release(source)
        if released:
            self.released(now)
        return released

    def released(self, now: float) -> None:
        """The e-stop was un-latched at `now`: the release alone does not move the base."""
        self._needs_fresh_after = now

    def counter_values(self) -> dict[str, int]:
        return {**self.counters.as_dict(), "estop_engagements": self.estop.engagements,
                "estop_releases_refused": self.estop.releases_refused}

    def on_sensors(self, *, bumper: bool, cliff: bool, wheel_drop: bool, now: float) -> None:
        self._bumper = bumper
        hazard = "cliff" if cliff else "wheel drop" if wheel_drop else ""
        if hazard and not self._hazard:
            self.counters.interlock_stops += 1
        if self._hazard and not hazard:
            self._needs_fresh_after = now
        self._hazard = hazard

    def on_link_lost(self, now: float) -> None:
        self._output = (0.0, 0.0)
        self._needs_fresh_after = now

    # -- output -----------------------------------------------------------------------------

    @property
    def estop_latched(self) -> bool:
        return self.estop.latched

    def active_faults(self) -> list[str]:
        faults = []
        if self.estop.latched:
            faults.append(self.estop.describe())
        if self._hazard:
            faults.append(f"{self._hazard} detected: motion refused until it clears")
        if self._bumper:
            faults.append("bumper pressed: forward motion refused")
        return faults

    def _stop(self, *reasons: str) -> SafeOutput:
        self._output = (0.0, 0.0)
        return SafeOutput(0.0, 0.0, reasons)

    def output(self, now: float, dt: float) -> SafeOutput:
        """The velocity to send now, `dt` seconds after the previous output."""
        if self.estop.latched:
            return self._stop("emergency stop")
        if self._hazard:
            return self._stop(self._hazard)
        if self._request_at is None:
            return self._stop("no command yet")
        if self._needs_fresh_after is not None:
            if self._request_at <= self._needs_fresh_after:
                return self._stop("waiting for a fresh command")
            self._needs_fresh_after = None
        if now - self._request_at > self.limits.watchdog_s:
            if not self._watchdog_tripped:
                self._watchdog_tripped = True
                self.counters.watchdog_stops += 1
            return self._stop("command watchdog")
        linear, angular = self._request
        reasons: list[str] = []
        if self._bumper and linear > 0:
            linear = 0.0
            self.counters.bumper_refusals += 1
            reasons.append("bumper pressed")
        limits = self.limits
        out_linear = _ramp(self._output[0], linear, limits.accel_linear, limits.decel_linear, dt)
        out_angular = _ramp(self._output[1], angular, limits.accel_angular, limits.decel_angular, dt)
        if self._bumper and out_linear > 0:
            out_linear = 0.0  # the ramp must not carry the base forward into the obstacle
        self._output = (out_linear, out_angular)
        if (out_linear, out_angular) != (linear, angular):
            reasons.append("acceleration limit")
        return SafeOutput(out_linear, out_angular, tuple(reasons))
