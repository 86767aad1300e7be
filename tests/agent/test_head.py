"""The camera head keeping the focus centred: the pan loop, the image's shift when the camera
turns, and the predictor allowing for a turn the agent made itself."""

from __future__ import annotations

import math

import pytest
import torch

from ease_agent.control.head import HeadConfig, HeadController, column_after_pan
from ease_agent.control.steering import bearing_of
from ease_agent.control.target_filter import TargetFilter
from ease_agent.perception.predictor import EventPredictor, PredictorConfig, shifted_columns

WIDTH = 224


def test_the_head_turns_towards_the_focus_at_its_rate_and_within_its_limits() -> None:
    config = HeadConfig(gain=0.5, max_rate_rad_s=1.5, pan_limits_rad=(-0.5, 0.5))
    head = HeadController(config)
    assert head.follow(WIDTH / 2, WIDTH) == 0.0  # centred: nothing to do
    assert head.follow(WIDTH / 2 - 3, WIDTH) == 0.0  # within the deadband
    near_left = 100.0
    turned = head.follow(near_left, WIDTH)
    assert turned == pytest.approx(0.5 * bearing_of(near_left, WIDTH))  # left is positive
    far_right = 220.0
    assert head.follow(far_right, WIDTH) == pytest.approx(-1.5 / 30)  # the rate limit
    for _ in range(60):
        head.follow(far_right, WIDTH)
    assert head.pan == pytest.approx(-0.5)  # held at the limit
    assert head.base_bearing(far_right, WIDTH) == pytest.approx(-0.5 + bearing_of(far_right, WIDTH))
    head.reset()
    assert head.pan == 0.0


def test_bad_head_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="servo"):
        HeadConfig(pan_limits_rad=(-2.0, 0.5))
    with pytest.raises(ValueError, match="gain"):
        HeadConfig(gain=0.0)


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


def test_columns_shift_by_whole_and_fractional_cells() -> None:
    ramp = torch.arange(8, dtype=torch.float32).repeat(2, 3, 1)  # C x H x W, column index as value
    assert shifted_columns(ramp, 2.0)[0, 0].tolist() == [0, 0, 0, 1, 2, 3, 4, 5]  # the edge repeats
    assert shifted_columns(ramp, -0.5)[0, 0].tolist() == [0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7]
    assert torch.equal(shifted_columns(ramp, 0.0), ramp)


def test_the_predictor_allows_for_the_cameras_own_turn() -> None:
    """A scene that moves two cells across the map between frames is a large error, unless the
    predictor is told the camera turned that far: then only the column coming into view errs."""
    torch.manual_seed(0)
    scene = torch.randn(16, 7, 12)
    before, after = scene[:, :, 2:9], scene[:, :, :7]  # the camera turned left: the scene moved right
    errors = {}
    for told in (0.0, 2.0):
        predictor = EventPredictor(PredictorConfig(channels=16, hidden=16, residual=True))
        predictor.step(before, learn=False)
        errors[told] = predictor.step(after, learn=False, camera_shift=told).cell_error
    assert errors[2.0][:, 2:].sum() == pytest.approx(0.0, abs=1e-6)  # the scene already seen
    assert errors[2.0].sum() < 0.5 * errors[0.0].sum()
    assert math.isfinite(float(errors[2.0].sum()))
