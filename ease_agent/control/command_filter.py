"""The agent's command filter: between the policy's motion primitive and the base.

The base driver has the last word on safety (`robot_core.safety`); this filter is the
agent's own good manners, so what it sends is already smooth and sensible:

- primitive to (v, w), clamped to velocity limits;
- acceleration and jerk limits, so switching primitives at 30 Hz does not jolt the base: the wish
  is low-passed (0.1 s), and the velocity follows it with an acceleration that moves by at most
  `jerk * dt` a step and eases off as the velocity nears its goal (sqrt(2 * jerk * error)), so
  it arrives without overshoot;
- refuse forward motion while a bumper is pressed (turning and backing off stay allowed);
- stop on a cliff or a wheel drop, when frames go stale, when the base's liveliness token is
  gone, and while the emergency stop is engaged. These stops are immediate (no ramp).

Every suppressed or altered command is counted by reason for the agent status.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from firmware_bridge.bus.messages import BaseSensors


@dataclass(frozen=True)
class CommandFilterConfig:
    max_linear: float = 0.5  # m/s (the Kobuki allows 0.7; the primitives need 0.3)
    max_angular: float = 1.5  # rad/s
    accel_linear: float = 0.6  # m/s^2
    accel_angular: float = 3.0  # rad/s^2
    jerk_linear: float = 6.0  # m/s^3
    jerk_angular: float = 30.0  # rad/s^3
    #: Time constant of the low-pass on the wish: switching primitives every frame averages out.
    smoothing_s: float = 0.1
    #: No new camera frame for this long means stop.
    stale_frame_s: float = 0.3
    #: A low-passed wish this close to the policy's (m/s or rad/s) is the policy's, exactly: a
    #: geometric approach never arrives, and a stop must be 0.0, not ever-smaller denormals.
    arrive_within: float = 1e-4


@dataclass
class _Axis:
    """One velocity axis: the wish is low-passed (time constant `smoothing_s`), then followed
    with limited acceleration and jerk."""

    max_accel: float
    max_jerk: float
    smoothing_s: float
    arrive_within: float
    goal: float = 0.0
    velocity: float = 0.0
    accel: float = 0.0

    def step(self, target: float, dt: float) -> float:
        # The low-pass is linear, so a wish that dithers between two primitives averages out
        # instead of driving the jerk-limited follower (which saturates) off to one side.
        self.goal += (target - self.goal) * dt / (self.smoothing_s + dt)
        if abs(target - self.goal) <= self.arrive_within:
            self.goal = target
        error = self.goal - self.velocity
        jerk_step = self.max_jerk * dt
        if abs(error) < jerk_step * dt and abs(self.accel) <= jerk_step:
            self.velocity, self.accel = self.goal, 0.0  # close enough: arrive
            return self.velocity
        # The largest acceleration from which the velocity can still arrive without overshoot
        # under the jerk limit (sqrt(2 j e)), less half a step of discretisation.
        magnitude = min(self.max_accel, max(0.0, math.sqrt(2 * self.max_jerk * abs(error)) - jerk_step / 2))
        wanted = math.copysign(magnitude, error)
        self.accel += max(-jerk_step, min(jerk_step, wanted - self.accel))
        new = self.velocity + self.accel * dt
        if (self.goal - new) * error <= 0:  # would pass the goal
            new, self.accel = self.goal, 0.0
        self.velocity = new
        return new

    def halt(self) -> None:
        self.goal = self.velocity = self.accel = 0.0

    def no_more_than(self, limit: float) -> None:
        """Drop at once to at most `limit` (a bumper: no forward motion)."""
        self.goal, self.velocity = min(self.goal, limit), min(self.velocity, limit)
        self.accel = min(self.accel, 0.0)


@dataclass
class FilterInputs:
    """What the filter knows about the world besides the policy's wish."""

    sensors: BaseSensors | None = None
    estop: bool = False
    base_alive: bool = True
    last_frame_at: float | None = None


@dataclass(frozen=True)
class FilteredCommand:
    linear: float
    angular: float
    reasons: tuple[str, ...] = ()


@dataclass
class CommandFilter:
    config: CommandFilterConfig = field(default_factory=CommandFilterConfig)

    def __post_init__(self) -> None:
        c = self.config
        self.linear = _Axis(c.accel_linear, c.jerk_linear, c.smoothing_s, c.arrive_within)
        self.angular = _Axis(c.accel_angular, c.jerk_angular, c.smoothing_s, c.arrive_within)
        self.interventions: Counter[str] = Counter()
        self.commands = 0

    def _stop_reasons(self, inputs: FilterInputs, now: float) -> list[str]:
        reasons = []
        if inputs.estop:
            reasons.append("estop")
        if not inputs.base_alive:
            reasons.append("base_gone")
        if inputs.last_frame_at is None or now - inputs.last_frame_at > self.config.stale_frame_s:
            reasons.append("stale_frames")
        sensors = inputs.sensors
        if sensors is not None:
            if sensors.cliff.left or sensors.cliff.centre or sensors.cliff.right:
                reasons.append("cliff")
            if sensors.wheel_drop.left or sensors.wheel_drop.right:
                reasons.append("wheel_drop")
        return reasons

    def apply(self, linear: float, angular: float, inputs: FilterInputs, now: float,
              dt: float) -> FilteredCommand:
        """The command to send for the policy's wish (linear, angular) at time `now`, `dt`
        seconds after the previous one."""
        self.commands += 1
        reasons: list[str] = []
        if not (math.isfinite(linear) and math.isfinite(angular)):
            reasons.append("non_finite")
            linear = angular = 0.0
        stops = self._stop_reasons(inputs, now)
        if stops:
            self.linear.halt()
            self.angular.halt()
            return self._count(FilteredCommand(0.0, 0.0, tuple(reasons + stops)))
        sensors = inputs.sensors
        if linear > 0 and sensors is not None and sensors.bumper.any:
            reasons.append("bumper")
            linear = 0.0
            self.linear.no_more_than(0.0)
        clamped_linear = max(-self.config.max_linear, min(self.config.max_linear, linear))
        clamped_angular = max(-self.config.max_angular, min(self.config.max_angular, angular))
        if (clamped_linear, clamped_angular) != (linear, angular):
            reasons.append("velocity_limit")
        out_linear = self.linear.step(clamped_linear, dt)
        out_angular = self.angular.step(clamped_angular, dt)
        if abs(out_linear - clamped_linear) > 1e-9 or abs(out_angular - clamped_angular) > 1e-9:
            reasons.append("smoothed")
        return self._count(FilteredCommand(out_linear, out_angular, tuple(reasons)))

    def _count(self, command: FilteredCommand) -> FilteredCommand:
        self.interventions.update(command.reasons)
        return command
