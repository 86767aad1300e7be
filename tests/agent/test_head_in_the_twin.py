"""The camera head in the twin: a pan command turns the camera (and the bearing the reward reads)
and not the base; the EASE agent with the head looks after a person who walks off to its side."""

from __future__ import annotations

import math

import pytest

from ease_agent import checkpoint
from ease_agent.control.controller import ControllerConfig, EaseController
from ease_agent.control.head import HeadConfig, column_after_pan
from ease_agent.evaluation.episodes import ControllerPolicy, run_episode
from ease_agent.evaluation.policies import checkpoint_of
from sim_twin.env import EaseTrackEnv
from sim_twin.task.primitives import INDEX

WIDTH = 224


def test_a_pan_command_turns_the_camera_and_not_the_base() -> None:
    env = EaseTrackEnv("room", target_bearing=0.3, target_actions=("stop",))
    try:
        _, start = env.reset(seed=3)
        env.point_head(0.3)
        for _ in range(15):
            _, _, _, _, info = env.step(INDEX["stop"])
    finally:
        env.close()
    assert info["bearing"] == pytest.approx(start["bearing"] - 0.3, abs=0.02)  # now faces the person
    assert info["robot"][2] == pytest.approx(start["robot"][2], abs=0.01)  # the base did not turn
    assert abs(info["bearing"]) < abs(start["bearing"])


@pytest.mark.timeout(300)
def test_the_agent_with_a_head_looks_after_a_person_walking_off_to_its_side() -> None:
    """Room seed 11, the person walks left from straight ahead: the head jumps left at least
    once and the person stays in view."""
    model = checkpoint.load(checkpoint_of("ease_focus_pid"), threads=1, backend="onnxruntime")
    controller = EaseController(model, ControllerConfig(steer="focus", head=HeadConfig()))
    policy = ControllerPolicy("ease_focus_pid (head)", controller)
    env = EaseTrackEnv("room", max_steps=240, target_bearing=0.0, target_heading=math.pi / 2,
                       target_actions=("walk",))
    pans = []
    act = policy.act

    def act_and_note(frame, info):  # type: ignore[no-untyped-def]
        action = act(frame, info)
        pans.append(policy.pan)
        return action

    policy.act = act_and_note  # type: ignore[method-assign]
    try:
        trace = run_episode(policy, env, seed=11)
    finally:
        env.close()
    assert controller.head is not None and controller.head.saccades >= 1
    assert max(pans) > 0.1, max(pans)  # it looked left, where the person went
    assert trace.in_view_share >= 0.8, trace.in_view_share


def test_the_controller_tells_the_head_the_turn_the_base_was_really_sent() -> None:
    """What the live agent does after the command filter: a base sent no turn undoes the
    reflex's counter-turn for the frame; a robot held altogether undoes the head's whole step,
    a jump and the track's move with it included."""
    model = checkpoint.load(checkpoint_of("ease_focus_pid"), threads=1, backend="onnxruntime")
    controller = EaseController(model, ControllerConfig(steer="focus", head=HeadConfig()))
    env = EaseTrackEnv("room", target_bearing=0.35, target_actions=("stop",))  # off to the left
    try:
        frame, _ = env.reset(seed=3)
        turning = jumped = None
        for _ in range(90):
            pan = controller.head.pan if controller.head is not None else 0.0
            saccades = controller.head.saccades if controller.head is not None else 0
            decision = controller.decide(frame)
            head, target = controller.head, controller.target
            assert head is not None and target is not None
            base_turn = decision.primitive.angular * controller.config.target_filter.dt
            if turning is None and base_turn != 0.0 and head.looking:
                turning, decided = decision, head.pan
                controller.base_commanded(0.0)
                assert head.pan == pytest.approx(decided + base_turn)
            elif jumped is None and head.saccades > saccades:
                jumped, shown = decision, target.point[0]
                turned = head.pan - pan + base_turn  # the camera's turn the track was moved by
                controller.base_commanded(0.0, head_moves=False)
                assert (head.pan, head.saccades) == (pan, saccades)
                assert column_after_pan(target.point[0], WIDTH, turned) == pytest.approx(shown)
            if turning is not None and jumped is not None:
                break
            frame, *_ = env.step(decision.action)
            env.point_head(head.pan)
    finally:
        env.close()
    assert turning is not None, "the agent never turned towards the person"
    assert jumped is not None, "the head never jumped"
