"""The EASE controller's steering by its own focus point (`ControllerConfig.steer = "focus"`): the
shipped checkpoint's perception in the twin, a person walking across the view, and the PID turning
after them; no label anywhere. Beside it the same episode with the robot standing still."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ease_agent import checkpoint
from ease_agent.control.controller import ControllerConfig, EaseController
from ease_agent.control.primitives import INDEX
from ease_agent.evaluation.baselines import StopPolicy
from ease_agent.evaluation.episodes import ControllerPolicy, run_episodes
from ease_agent.models import shipped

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


def test_focus_steering_stands_until_it_has_a_focus_and_backs_off_a_pressed_bumper(model) -> None:  # type: ignore[no-untyped-def]
    controller = EaseController(model, ControllerConfig(steer="focus"))
    rng = np.random.default_rng(0)
    first = controller.decide(rng.integers(0, 255, (224, 224, 3), dtype=np.uint8))
    assert first.action == INDEX["stop"]  # perception has no error map before its second frame
    for _ in range(4):
        decision = controller.decide(rng.integers(0, 255, (224, 224, 3), dtype=np.uint8), bumper=True)
    assert controller.target is not None and controller.target.started
    assert decision.primitive.linear < 0


def test_the_policy_drives_by_default_and_a_bad_steer_is_refused(model) -> None:  # type: ignore[no-untyped-def]
    assert EaseController(model).config.steer == "policy"
    with pytest.raises(ValueError, match="steer must be"):
        ControllerConfig(steer="wheel")  # type: ignore[arg-type]
