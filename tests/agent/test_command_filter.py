"""Each rule of the agent's command filter."""

from __future__ import annotations

import math

import pytest

from ease_agent.control.command_filter import CommandFilter, CommandFilterConfig, FilterInputs
from firmware_bridge.bus.messages import BaseSensors, LeftCentreRight, LeftRight

DT = 1 / 30


def sensors(**changes: object) -> BaseSensors:
    return BaseSensors(battery_voltage=16.0, battery_percent=90.0, **changes)  # type: ignore[arg-type]


def fresh(now: float = 0.0, **changes: object) -> FilterInputs:
    inputs = FilterInputs(last_frame_at=now)
    for key, value in changes.items():
        setattr(inputs, key, value)
    return inputs


def run(filter_: CommandFilter, linear: float, angular: float, steps: int, **changes: object) -> list[tuple]:
    out = []
    for i in range(steps):
        now = i * DT
        command = filter_.apply(linear, angular, fresh(now, **changes), now, DT)
        out.append((command.linear, command.angular, command.reasons))
    return out


def test_acceleration_and_jerk_are_limited_and_the_target_is_reached_without_overshoot() -> None:
    config = CommandFilterConfig()
    out = run(CommandFilter(config), 0.3, 0.0, 60)
    velocities = [v for v, _, _ in out]
    accels = [(b - a) / DT for a, b in zip([0.0, *velocities], velocities, strict=False)]
    jerks = [(b - a) / DT for a, b in zip([0.0, *accels], accels, strict=False)]
    assert max(accels) <= config.accel_linear + 1e-9
    assert max(abs(j) for j in jerks) <= config.jerk_linear + 1e-6
    assert velocities[-1] == pytest.approx(0.3) and max(velocities) <= 0.3 + 1e-12
    assert velocities[0] < 0.3 / 10  # no jump at the start
    assert out[0][2] == ("smoothed",)


def test_switching_primitives_every_frame_does_not_jolt_the_base() -> None:
    config = CommandFilterConfig()
    command_filter = CommandFilter(config)
    angular = []
    for i in range(600):  # turn left / turn right alternating at 30 Hz, for 20 s
        wish = math.radians(30) * (1 if i % 2 else -1)
        angular.append(command_filter.apply(0.0, wish, fresh(i * DT), i * DT, DT).angular)
    steps = [abs(b - a) for a, b in zip(angular, angular[1:], strict=False)]
    assert max(steps) <= config.accel_angular * DT + 1e-9
    assert max(abs(w) for w in angular) < math.radians(30) / 4  # the dither is smoothed away


def test_velocity_limits() -> None:
    command_filter = CommandFilter(CommandFilterConfig(max_linear=0.2))
    out = run(command_filter, 0.6, 0.0, 60)
    assert out[-1][0] == pytest.approx(0.2, abs=1e-3)
    assert "velocity_limit" in out[-1][2]
    assert command_filter.interventions["velocity_limit"] == 60


def test_a_pressed_bumper_refuses_forward_motion_but_allows_turning_and_backing_off() -> None:
    pressed = sensors(bumper=LeftCentreRight(centre=True))
    command_filter = CommandFilter()
    run(command_filter, 0.3, 0.0, 30)
    out = run(command_filter, 0.3, 0.5, 30, sensors=pressed)
    assert out[0][0] == 0.0 and all(v == 0.0 for v, _, _ in out)
    assert out[-1][1] == pytest.approx(0.5, abs=1e-3) and "bumper" in out[-1][2]
    back = run(CommandFilter(), -0.2, 0.0, 40, sensors=pressed)
    assert back[-1][0] == pytest.approx(-0.2, abs=1e-3) and "bumper" not in back[-1][2]


@pytest.mark.parametrize(("changes", "reason"), [
    ({"sensors": sensors(cliff=LeftCentreRight(left=True))}, "cliff"),
    ({"sensors": sensors(wheel_drop=LeftRight(right=True))}, "wheel_drop"),
    ({"estop": True}, "estop"),
    ({"base_alive": False}, "base_gone"),
])
def test_hazards_stop_at_once(changes: dict[str, object], reason: str) -> None:
    command_filter = CommandFilter()
    assert run(command_filter, 0.3, 0.5, 40)[-1][0] == pytest.approx(0.3, abs=1e-3)
    out = run(command_filter, 0.3, 0.5, 5, **changes)
    assert all(v == 0.0 and w == 0.0 and reason in reasons for v, w, reasons in out)
    assert command_filter.interventions[reason] == 5
    # Once clear, motion resumes smoothly from standstill rather than where it was.
    resumed = run(command_filter, 0.3, 0.0, 1)
    assert 0.0 < resumed[0][0] < 0.05


def test_stale_frames_stop_the_base() -> None:
    config = CommandFilterConfig(stale_frame_s=0.3)
    command_filter = CommandFilter(config)
    inputs = FilterInputs(last_frame_at=0.0)
    assert command_filter.apply(0.3, 0.0, inputs, 0.2, DT).reasons == ("smoothed",)
    late = command_filter.apply(0.3, 0.0, inputs, 0.31, DT)
    assert (late.linear, late.angular) == (0.0, 0.0) and "stale_frames" in late.reasons
    never = command_filter.apply(0.3, 0.0, FilterInputs(), 0.0, DT)
    assert "stale_frames" in never.reasons


def test_non_finite_wishes_become_a_stop() -> None:
    command_filter = CommandFilter()
    command = command_filter.apply(math.nan, math.inf, fresh(), 0.0, DT)
    assert (command.linear, command.angular) == (0.0, 0.0) and "non_finite" in command.reasons


@pytest.mark.parametrize(("linear", "angular"), [(0.3, 0.0), (0.0, -1.0), (-0.1, 0.8)])
def test_a_stop_arrives_at_exactly_zero_and_a_wish_exactly(linear: float, angular: float) -> None:
    """A geometric low-pass never reaches its goal: without arriving, a stop would send ever
    smaller (at last denormal) velocities instead of 0.0 for as long as the policy stops."""
    filter_ = CommandFilter()
    moving = run(filter_, linear, angular, 90)
    assert moving[-1][:2] == (linear, angular)  # the wish itself, not a value near it
    stopping = run(filter_, 0.0, 0.0, 300)
    arrived = next(i for i, (v, w, _) in enumerate(stopping) if v == 0.0 and w == 0.0)
    assert arrived < 60  # within 2 s, ramped by the acceleration limits
    assert all(v == 0.0 and w == 0.0 for v, w, _ in stopping[arrived:])
    assert all(abs(v) >= 1e-6 or v == 0.0 for v, _, _ in stopping)  # no tail of tiny values
    assert all(abs(w) >= 1e-6 or w == 0.0 for _, w, _ in stopping)
    assert stopping[-1][2] == ()  # arrived: no longer "smoothed"
