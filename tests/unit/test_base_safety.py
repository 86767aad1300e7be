"""Every safety rule of the base on its own, with a simulated clock."""

from __future__ import annotations

import math

import pytest

from robot_core.safety import BaseLimits, BaseSafety

DT = 0.02


def run(safety: BaseSafety, start: float, seconds: float) -> tuple[float, float]:
    out = None
    t = start
    while t < start + seconds - 1e-9:
        t += DT
        out = safety.output(t, DT)
    assert out is not None
    return out.linear, out.angular


def test_speed_ramps_up_within_the_acceleration_limit_and_is_clamped() -> None:
    safety = BaseSafety()
    safety.on_command(5.0, 0.0, now=0.0)  # far above 0.7 m/s
    first = safety.output(DT, DT)
    assert first.linear == pytest.approx(0.3 * DT) and "acceleration limit" in first.reasons
    safety.on_command(5.0, 0.0, now=0.3)
    assert run(safety, 0.3, 0.2)[0] <= 0.3 * 0.24 + 1e-9
    for t in range(30):  # keep commanding for 3 s
        safety.on_command(5.0, 0.0, now=0.5 + 0.1 * t)
        run(safety, 0.5 + 0.1 * t, 0.1)
    assert safety.output(3.5 + DT, DT).linear == pytest.approx(0.7)
    assert safety.counters.clamped > 0


def test_watchdog_stops_at_once_after_silence() -> None:
    safety = BaseSafety(BaseLimits(accel_linear=100.0, decel_linear=100.0))
    safety.on_command(0.5, 0.0, now=0.0)
    assert safety.output(0.4, DT).linear == pytest.approx(0.5)
    stopped = safety.output(0.51, DT)
    assert (stopped.linear, stopped.angular) == (0.0, 0.0) and stopped.reasons == ("command watchdog",)
    assert safety.counters.watchdog_stops == 1


def test_bumper_refuses_forward_but_allows_turning_and_reversing() -> None:
    safety = BaseSafety(BaseLimits(accel_linear=100.0, accel_angular=100.0))
    safety.on_sensors(bumper=True, cliff=False, wheel_drop=False, now=0.0)
    safety.on_command(0.3, 0.5, now=0.0)
    out = safety.output(DT, DT)
    assert out.linear == 0.0 and out.angular > 0 and "bumper pressed" in out.reasons
    safety.on_command(-0.2, 0.0, now=0.05)
    assert safety.output(0.05 + DT, DT).linear < 0


@pytest.mark.parametrize("hazard", ["cliff", "wheel_drop"])
def test_cliff_or_wheel_drop_stops_until_cleared_and_a_fresh_command(hazard: str) -> None:
    safety = BaseSafety(BaseLimits(accel_linear=100.0))
    flags = {"bumper": False, "cliff": False, "wheel_drop": False}
    safety.on_command(0.3, 0.0, now=0.0)
    assert safety.output(DT, DT).linear > 0
    safety.on_sensors(**{**flags, hazard: True}, now=0.05)
    assert safety.output(0.06, DT).linear == 0.0
    safety.on_command(-0.3, 0.0, now=0.07)  # even backing off is refused while it lasts
    assert safety.output(0.08, DT).linear == 0.0
    safety.on_sensors(**flags, now=0.1)
    assert safety.output(0.11, DT).reasons == ("waiting for a fresh command",)
    safety.on_command(0.2, 0.0, now=0.12)
    assert safety.output(0.13, DT).linear > 0


def test_emergency_stop_latches_until_released_then_needs_a_fresh_command() -> None:
    safety = BaseSafety(BaseLimits(accel_linear=100.0))
    safety.on_command(0.3, 0.0, now=0.0)
    safety.on_estop(now=0.01, source="ease_agent", reason="person too close")
    for t in (0.02, 0.1, 0.2):
        safety.on_command(0.3, 0.0, now=t)
        assert safety.output(t + 0.001, DT).linear == 0.0
    assert safety.estop_latched and "ease_agent: person too close" in safety.active_faults()[0]
    assert safety.on_release(now=0.3) is False and safety.estop_latched  # not who engaged it
    assert safety.on_release(now=0.3, source="ease_agent") is True
    assert safety.output(0.31, DT).linear == 0.0  # released, but the old command is stale
    safety.on_command(0.3, 0.0, now=0.32)
    assert safety.output(0.33, DT).linear > 0


def test_link_loss_needs_a_fresh_command_to_resume() -> None:
    safety = BaseSafety(BaseLimits(accel_linear=100.0))
    safety.on_command(0.3, 0.0, now=0.0)
    safety.on_link_lost(now=0.1)
    assert safety.output(0.11, DT).linear == 0.0
    safety.on_command(0.3, 0.0, now=0.2)
    assert safety.output(0.21, DT).linear > 0


def test_non_finite_command_is_refused() -> None:
    with pytest.raises(ValueError):
        BaseSafety().on_command(math.nan, 0.0, now=0.0)


def test_no_command_means_no_motion() -> None:
    assert BaseSafety().output(1.0, DT).linear == 0.0


def test_an_estop_engaged_by_two_sources_needs_both_releases_or_the_operators() -> None:
    safety = BaseSafety()
    safety.on_estop(now=0.0, source="ease_agent")
    safety.on_estop(now=0.1, source="base_driver")
    assert safety.on_release(now=0.2, source="ease_agent") is False and safety.estop_latched
    assert "base_driver" in safety.active_faults()[0] and "ease_agent" not in safety.active_faults()[0]
    assert safety.on_release(now=0.3, source="twin") is False and safety.estop_latched
    safety.on_estop(now=0.4, source="ease_agent")
    assert safety.on_release(now=0.5, source="operator") is True and not safety.estop_latched
    assert safety.counter_values()["estop_engagements"] == 1
    assert safety.counter_values()["estop_releases_refused"] == 1
