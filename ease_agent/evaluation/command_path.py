"""The live command path in a lock-step episode: what lies between a decision and the wheels when
`ease agent` drives the twin or the robot, and does not in `ease eval`'s episodes (there a
primitive sets the wheels for the next frame, at once).

Live, the decided primitive goes through the agent's command filter (a 0.1-s low-pass and the
acceleration and jerk limits, `control/command_filter.py`), reaches the base a frame or so later
(capture, perception and the bus), and the base's own safety ramp (`robot_core/safety.py`,
the twin's and the drivers') shapes it again at the base's tick. `LiveCommandPath` puts the same
three in front of `EaseTrackEnv.step_velocity`, so a policy can be scored through them:
`benchmarks/measure_command_path.py`.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass
from typing import Any

from ease_agent.control.command_filter import CommandFilter, CommandFilterConfig, FilterInputs
from robot_core.safety import BaseLimits, BaseSafety
from sim_twin.env import FRAME_S, EaseTrackEnv
from sim_twin.world import TICK_S

#: The twin's base runs its safety ramp this many times a frame (its node's tick).
TICKS_PER_FRAME = round(FRAME_S / TICK_S)


@dataclass(frozen=True)
class CommandPathConfig:
    command_filter: bool = True  # the agent's filter (off: the primitive as it is)
    delay_frames: int = 1  # frames between a decision and the base receiving it
    base_ramp: bool = True  # the base's acceleration ramp

    def __post_init__(self) -> None:
        if self.delay_frames < 0:
            raise ValueError(f"a command cannot arrive before it is sent: delay_frames {self.delay_frames}")


class LiveCommandPath:
    """An `EaseTrackEnv` whose `step(action)` drives the base through the live command path.
    Everything else is the environment's own (`run_episode` takes it as it is)."""

    def __init__(self, env: EaseTrackEnv, config: CommandPathConfig | None = None,
                 filter_config: CommandFilterConfig | None = None, limits: BaseLimits | None = None) -> None:
        self.env, self.config = env, config or CommandPathConfig()
        self._filter_config, self._limits = filter_config or CommandFilterConfig(), limits or BaseLimits()
        self._begin()

    def __getattr__(self, name: str) -> Any:  # the environment's own attributes (scenario, point_head...)
        return getattr(self.env, name)

    def _begin(self) -> None:
        self.filter = CommandFilter(self._filter_config)
        self.safety = BaseSafety(self._limits)
        self.in_flight: collections.deque[tuple[float, float]] = collections.deque(
            [(0.0, 0.0)] * self.config.delay_frames)
        self.time = 0.0

    def reset(self, **options: Any):  # type: ignore[no-untyped-def]
        self._begin()
        return self.env.reset(**options)

    def step(self, action: int):  # type: ignore[no-untyped-def]
        primitive = self.env.primitives[int(action)]
        linear, angular = primitive.linear, primitive.angular
        self.time += FRAME_S
        if self.config.command_filter:  # a fresh frame every step: the filter's stops do not fire
            fresh = FilterInputs(last_frame_at=self.time)
            sent = self.filter.apply(linear, angular, fresh, self.time, FRAME_S)
            linear, angular = sent.linear, sent.angular
        self.in_flight.append((linear, angular))
        linear, angular = self.in_flight.popleft()
        if self.config.base_ramp:
            linear, angular = self._ramped(linear, angular)
        return self.env.step_velocity(linear, angular)

    def _ramped(self, linear: float, angular: float) -> tuple[float, float]:
        """The base's ramp over the frame's ticks; the wheels are set once a frame here, to the
        ticks' mean (the twin sets them every tick: the same distance, a frame's resolution)."""
        self.safety.on_command(linear, angular, self.time)
        bumper = bool(self.env.world.bumper())
        self.safety.on_sensors(bumper=bumper, cliff=False, wheel_drop=False, now=self.time)
        tick = FRAME_S / TICKS_PER_FRAME
        outputs = [self.safety.output(self.time + k * tick, tick) for k in range(TICKS_PER_FRAME)]
        return (sum(o.linear for o in outputs) / TICKS_PER_FRAME,
                sum(o.angular for o in outputs) / TICKS_PER_FRAME)
