"""The camera head: held still while the base turns, a jump to a focus near the edge, and the
track moved with the camera's turn."""

from __future__ import annotations

import math

import pytest
import torch

from ease_agent.control.head import HeadConfig, HeadController, column_after_pan
from ease_agent.control.steering import bearing_of
from ease_agent.control.target_filter import TargetFilter

WIDTH = 224


def test_the_head_holds_still_while_the_base_turns_and_jumps_to_a_focus_near_the_edge() -> None:
    head = HeadController(HeadConfig(saccade_above_rad=math.radians(12), settle_frames=2,
                                     pan_limits_rad=(-0.6, 0.6)))
    base_turn = math.radians(30) / 30  # the base turning left at 30 deg/s, for one frame
    # The focus is near the centre: the head turns against the base and the camera holds still.
    assert head.step(WIDTH / 2 + 10, WIDTH, base_turn) == pytest.approx(0.0)
    assert head.pan == pytest.approx(-base_turn)
    assert head.looking
    # Far to the left: one jump to face it, then no focus measured until it is over and settled.
    far_left = 20.0
    turned = head.step(far_left, WIDTH, 0.0)
    assert turned == pytest.approx(bearing_of(far_left, WIDTH))
    assert head.saccades == 1
    frames_blind = math.ceil(turned / (math.pi / 30)) + 2
    for _ in range(frames_blind):
        assert not head.looking
        assert head.step(far_left, WIDTH, 0.0) == 0.0  # no second jump on the same, stale focus
    assert head.looking
    # At its limit the head cannot hold the camera still: the camera turns with the base.
    for _ in range(30):  # a focus that stays far right: jump after jump, each after its settling
        head.step(219.0, WIDTH, 0.0)
    assert head.pan == pytest.approx(-0.6)
    while not head.looking:
        head.step(WIDTH / 2, WIDTH, 0.0)
    assert head.step(WIDTH / 2, WIDTH, base_turn) == pytest.approx(base_turn)  # would go past -0.6
    assert head.base_bearing(WIDTH / 2, WIDTH) == pytest.approx(-0.6)
    head.reset()
    assert (head.pan, head.saccades, head.looking) == (0.0, 0, True)


def test_without_stabilising_the_head_turns_with_the_base() -> None:
    head = HeadController(HeadConfig(stabilise=False))
    assert head.step(WIDTH / 2, WIDTH, 0.02) == pytest.approx(0.02)
    assert head.pan == 0.0


def test_bad_head_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="servo"):
        HeadConfig(pan_limits_rad=(-2.0, 0.5))
    with pytest.raises(ValueError, match="positive"):
        HeadConfig(saccade_above_rad=0.0)
    with pytest.raises(ValueError, match="settle"):
        HeadConfig(settle_frames=-1)


@pytest.mark.parametrize("column", [20.0, 112.0, 190.0])
def test_a_pan_moves_a_still_point_across_the_image_as_the_camera_does(column: float) -> None:
    bearing = bearing_of(column, WIDTH)
    assert column_after_pan(column, WIDTH, bearing) == pytest.approx(WIDTH / 2)  # turned to face it
    there = column_after_pan(column, WIDTH, 0.2)  # a turn to the left: the point moves right
    assert there > column
    assert column_after_pan(there, WIDTH, -0.2) == pytest.approx(column)


def test_the_track_moves_with_the_camera() -> None:
    target = TargetFilter(WIDTH, WIDTH)
    alpha = torch.full((7, 7), 0.2 / 48)
    alpha[3, 1] = 0.8
    for _ in range(10):
        target.update((60.0, 112.0), alpha)
    target.camera_panned(lambda x: column_after_pan(x, WIDTH, bearing_of(60.0, WIDTH)))
    assert target.point[0] == pytest.approx(WIDTH / 2, abs=1.0)


def test_the_reflex_turns_against_the_turn_the_base_is_really_sent() -> None:
    """Live, the command filter ramps a turn and holds the base under an emergency stop: told
    afterwards, the head turns against what the base will do, not what was decided."""
    head = HeadController(HeadConfig(pan_limits_rad=(-0.6, 0.6)))
    decided = math.radians(30) / 30
    head.step(WIDTH / 2, WIDTH, decided)
    assert head.pan == pytest.approx(-decided)
    head.base_turned(0.0)  # the base is sent no turn at all
    assert head.pan == pytest.approx(0.0)
    head.step(WIDTH / 2, WIDTH, decided)
    head.base_turned(decided / 3)  # ramping up
    assert head.pan == pytest.approx(-decided / 3)
    # Not sent at all (the agent holds the robot): the step, a jump included, is undone.
    before = (head.pan, head.blind, head.saccades)
    head.step(20.0, WIDTH, decided)
    assert head.saccades == before[2] + 1
    head.undo()
    assert (head.pan, head.blind, head.saccades) == before
    unsteady = HeadController(HeadConfig(stabilise=False))
    unsteady.step(WIDTH / 2, WIDTH, decided)
    unsteady.base_turned(0.0)
    assert unsteady.pan == 0.0
