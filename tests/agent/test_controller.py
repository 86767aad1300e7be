"""The EASE controller's steering by its own focus point (`ControllerConfig.steer = "focus"`): the
shipped checkpoint's perception in the twin, a person walking across the view, and the PID turning
after them; a person far off, at the reward's distance and too near, and the PID keeping the
distance the focus row says; no label anywhere. Beside them the robot standing still or only
turning."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ease_agent import checkpoint
from ease_agent.control.controller import ControllerConfig, EaseController
from ease_agent.evaluation.baselines import StopPolicy
from ease_agent.evaluation.episodes import ControllerPolicy, run_episodes
from ease_agent.shipped import shipped
from sim_twin import scenarios
from sim_twin.task.primitives import INDEX

# Learns, trains or compares learned behaviour: the suite runs it again under other CPU kernels.
pytestmark = pytest.mark.learning

FRAMES = 240  # 8 s


@pytest.fixture(scope="module")
def model():  # type: ignore[no-untyped-def]
    return checkpoint.load(shipped("ease"), threads=1, backend="onnxruntime")


def walk_across(policy, heading: float):  # type: ignore[no-untyped-def]
    """The person starts straight ahead and walks across the view, `heading` rad (world frame)."""
    return run_episodes(policy, "room", [11], max_steps=FRAMES, target_bearing=0.0, target_heading=heading,
                        target_actions=("walk",))[0]


@pytest.mark.timeout(300)
@pytest.mark.parametrize("heading", [math.pi / 2, -math.pi / 2], ids=["walks-left", "walks-right"])
def test_focus_steering_turns_after_a_person_walking_across_the_view(model, heading: float) -> None:  # type: ignore[no-untyped-def]
    focus = EaseController(model, ControllerConfig(steer="focus"))
    steered = walk_across(ControllerPolicy("ease_focus_pid", focus), heading)
    still = walk_across(StopPolicy(), heading)
    yaw = steered.robot[-1][2] - steered.robot[0][2]
    yaw = math.atan2(math.sin(yaw), math.cos(yaw))
    assert math.copysign(1, heading) * yaw > math.radians(15), f"turned {math.degrees(yaw):.0f} deg"
    assert steered.in_view_share > still.in_view_share + 0.2, (steered.in_view_share, still.in_view_share)
    assert steered.score.reward > still.score.reward


@pytest.mark.timeout(300)
def test_the_cleaned_and_smoothed_focus_still_turns_after_a_walking_person(model) -> None:  # type: ignore[no-untyped-def]
    """The band-free, time-averaged focus measurement (`focus_measure="bands"`,
    `focus_smoothing`) still follows a person across the view: what it takes out is what spans
    a row, and the average lags the person by a few frames only."""
    config = ControllerConfig(steer="focus", focus_measure="bands", focus_smoothing=0.7)
    steered = walk_across(ControllerPolicy("ease_focus_pid", EaseController(model, config)), math.pi / 2)
    still = walk_across(StopPolicy(), math.pi / 2)
    yaw = steered.robot[-1][2] - steered.robot[0][2]
    assert math.atan2(math.sin(yaw), math.cos(yaw)) > math.radians(15)
    assert steered.in_view_share > still.in_view_share + 0.2, (steered.in_view_share, still.in_view_share)


def test_focus_steering_stands_until_it_has_a_focus_and_backs_off_a_pressed_bumper(model) -> None:  # type: ignore[no-untyped-def]
    controller = EaseController(model, ControllerConfig(steer="focus"))
    controller.reset()  # a new stream: the module's model (its perception) served the tests before
    rng = np.random.default_rng(0)
    first = controller.decide(rng.integers(0, 255, (224, 224, 3), dtype=np.uint8))
    assert first.action == INDEX["stop"]  # perception has no error map before its second frame
    assert first.focus is None
    for _ in range(4):
        decision = controller.decide(rng.integers(0, 255, (224, 224, 3), dtype=np.uint8), bumper=True)
    assert controller.target is not None and controller.target.started
    assert decision.focus is not None and all(0 <= v <= 224 for v in decision.focus)  # what the filter took
    assert decision.primitive.linear < 0


def stands_at(policy, distance: float):  # type: ignore[no-untyped-def]
    """The person starts `distance` straight ahead and waves there (moving, so the error map
    has them, but going nowhere)."""
    room = scenarios.resolve("room")
    scenario = replace(room, target=replace(room.target, start_distance=(distance, distance),
                                            start_bearing_deg=0.0))
    return run_episodes(policy, scenario, [11], max_steps=FRAMES, target_actions=("wave",))[0]


def gap(trace) -> float:  # type: ignore[no-untyped-def]
    (rx, ry, _), (tx, ty, _) = trace.robot[-1], trace.target[-1]
    return math.hypot(tx - rx, ty - ry)


@pytest.mark.timeout(600)
def test_focus_steering_closes_in_on_a_far_person_backs_off_a_near_one_and_holds_between(model) -> None:  # type: ignore[no-untyped-def]
    def focus(keep_distance: bool = True) -> ControllerPolicy:
        config = ControllerConfig(steer="focus", focus_distance=keep_distance)
        return ControllerPolicy("ease_focus_pid", EaseController(model, config))

    far, far_turning = stands_at(focus(), 4.5), stands_at(focus(False), 4.5)
    near, too_near = stands_at(focus(), 2.5), stands_at(focus(), 1.6)
    # From either side it settles at one distance: it closed in on the far person (turning
    # alone stays at 4.5 m) and backed off the near one (the chest high in the image).
    settled = [gap(far), gap(near), gap(too_near)]
    assert max(settled) - min(settled) < 0.6, settled
    assert gap(far) < gap(far_turning) - 0.5 and far.score.reward > far_turning.score.reward, settled
    assert gap(too_near) > 2.0, settled
    # Where it settles is the row's reading of the person: on Lite0's stride-16 error map a
    # waving person's peak is on the arms, above the 1.2 m the reading takes, so they read nearer
    # than they are and it holds them at about 3.7 m rather than d* = 2.5 (measured; the
    # twin-pretrained encoder's chest-high peak held 2.5). Neither into the person nor away.
    assert 2.0 < gap(near) < 4.2, settled


def test_the_policy_drives_by_default_and_a_bad_steer_is_refused(model) -> None:  # type: ignore[no-untyped-def]
    assert EaseController(model).config.steer == "policy"
    with pytest.raises(ValueError, match="steer must be"):
        ControllerConfig(steer="wheel")  # type: ignore[arg-type]
