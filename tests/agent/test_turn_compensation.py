"""The track moved by the base's turn (`ControllerConfig.turn_compensation`): in the twin a base
turning for a frame turns by its primitive's rate times the frame, and a still person's column
moves as `head.column_after_pan` says; the controller moves its track by the decision's turn,
corrects it to the turn the base was really sent, and leaves it alone when the option is off or a
head turns the camera instead."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ease_agent import checkpoint
from ease_agent.control.controller import ControllerConfig, EaseController
from ease_agent.control.head import HeadConfig, column_after_pan
from ease_agent.control.steering import focal_px
from ease_agent.evaluation.policies import checkpoint_of
from sim_twin.env import EaseTrackEnv
from sim_twin.task.primitives import INDEX

WIDTH = 224
DT = 1 / 30


def column_of(bearing: float) -> float:
    """Where the pinhole camera sees a point at `bearing` (rad, left positive)."""
    return WIDTH / 2 - focal_px(WIDTH) * math.tan(bearing)


def test_a_still_persons_column_moves_as_the_base_turn_predicts() -> None:
    env = EaseTrackEnv("room", target_bearing=0.3, target_actions=("stop",))
    try:
        _, info = env.reset(seed=3)
        predicted, yaws = column_of(info["bearing"]), [info["robot"][2]]
        turn = env.primitives[INDEX["turn_right"]].angular * DT
        for _ in range(20):
            _, _, _, _, info = env.step(INDEX["turn_right"])
            predicted = column_after_pan(predicted, WIDTH, turn)
            yaws.append(info["robot"][2])
    finally:
        env.close()
    per_frame = np.diff(np.unwrap(yaws))[2:]  # after the wheels' first frames of spin-up
    assert per_frame == pytest.approx(turn, rel=0.05)
    assert column_of(info["bearing"]) == pytest.approx(predicted, abs=4.0)  # of 224 px
    assert predicted < column_of(0.3) - 40  # a right turn: the person moved left in the view


def a_turning_frame(controller: EaseController) -> float:
    """Run the agent on a person standing off to its left until its track is kept and it turns
    towards them; the decision's turn (rad)."""
    env = EaseTrackEnv("room", target_bearing=0.35, target_actions=("stop",))
    try:
        frame, _ = env.reset(seed=3)
        for _ in range(90):
            decision = controller.decide(frame)
            turn = decision.primitive.angular * DT
            if controller.target is not None and controller.target.started and turn != 0.0:
                return turn
            frame, *_ = env.step(decision.action)
    finally:
        env.close()
    raise AssertionError("the agent never turned towards the person")


@pytest.fixture(scope="module")
def model():  # type: ignore[no-untyped-def]
    return checkpoint.load(checkpoint_of("ease_focus_pid"), threads=1, backend="onnxruntime")


def test_the_track_moves_by_the_turn_the_base_is_sent(model) -> None:  # type: ignore[no-untyped-def]
    controller = EaseController(model, ControllerConfig(steer="focus", turn_compensation=True))
    turn = a_turning_frame(controller)
    target = controller.target
    assert target is not None
    moved = target.point[0]
    controller.base_commanded(0.0)  # the command filter held the base: nothing to move by
    unmoved = target.point[0]
    assert column_after_pan(unmoved, WIDTH, turn) == pytest.approx(moved)
    assert abs(moved - unmoved) > 1.0
    controller.base_commanded(turn / DT)  # sent after all: moved again, by the turn once
    assert target.point[0] == pytest.approx(moved)
    assert "/turn" in controller.config.focus_measurement


@pytest.mark.parametrize("config", [ControllerConfig(steer="focus"),
                                    ControllerConfig(steer="focus", turn_compensation=True,
                                                     head=HeadConfig())],
                         ids=["off", "with a head"])
def test_no_compensation_when_off_or_a_head_turns_the_camera(model, config) -> None:  # type: ignore[no-untyped-def]
    controller = EaseController(model, config)
    a_turning_frame(controller)
    target = controller.target
    assert target is not None
    before = target.point[0]
    controller.base_commanded(0.0)  # with a head, its reflex alone changes
    assert target.point[0] == before
    assert "/turn" not in config.focus_measurement
