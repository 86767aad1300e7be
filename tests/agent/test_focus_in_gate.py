"""The focus taken within the kept track's gate (`ControllerConfig.focus_in_gate`,
`controller.within_gate`): a person erring more elsewhere no longer takes the frame from the
tracked one; of two in the gate the motion prior can prefer the predicted one; a gate whose best
cell errs no more than much of the view gives no focused measurement; a lost or unstarted track
leaves the view's strongest; and the gate's distances are the ones the track's update uses."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from ease_agent.control.controller import ControllerConfig, within_gate
from ease_agent.control.target_filter import TargetFilter
from ease_agent.perception.error_map import DEFAULT_TAU, attention

SIZE = 224
CELL = SIZE / 7


def centre(row: int, col: int) -> tuple[float, float]:
    return ((col + 0.5) * CELL, (row + 0.5) * CELL)


def focused_alpha() -> torch.Tensor:
    return attention(torch.eye(7) * 5 + 0.1, SIZE, SIZE).alpha


def a_track_walking_right(frames: int = 12) -> TargetFilter:
    """A track fed a person walking right along row 3 at 2 px a frame, from column 2's centre:
    it predicts about x = 104, y = 112 next, cell (3, 3)'s centre 8 px off, (3, 4)'s 40."""
    target = TargetFilter(SIZE, SIZE)
    x0, y = centre(3, 2)
    for frame in range(frames):
        target.update((x0 + 2.0 * frame, y), focused_alpha())
    assert target.measured and not target.lost
    return target


def errors(cells: dict[tuple[int, int], float], background: float = 0.2) -> torch.Tensor:
    error = torch.full((7, 7), background)
    for cell, value in cells.items():
        error[cell] = value
    return error


def gated(error: torch.Tensor, target: TargetFilter, weight: float = 0.0):  # type: ignore[no-untyped-def]
    return within_gate(error, target, SIZE, SIZE, DEFAULT_TAU, weight)


def test_a_person_erring_more_elsewhere_does_not_take_the_tracked_ones_frame() -> None:
    target = a_track_walking_right()
    error = errors({(3, 3): 3.0, (0, 6): 5.0})  # the tracked person, and another erring more
    assert attention(error, SIZE, SIZE).cell == (0, 6)  # the view's strongest, which the gate refuses
    for weight in (0.0, 1.0):
        focus = gated(error, target, weight)
        assert focus.cell == (3, 3) and focus.point == centre(3, 3)
        assert target.is_focused(focus.alpha)  # a measurement the track takes
        assert float(focus.alpha.sum()) == pytest.approx(1.0)


def test_of_two_in_the_gate_the_strongest_wins_or_the_motion_prior_prefers_the_predicted() -> None:
    target = a_track_walking_right()
    error = errors({(3, 3): 3.0, (3, 4): 3.2})
    assert gated(error, target, 0.0).cell == (3, 4)
    assert gated(error, target, 1.0).cell == (3, 3)


def test_a_gate_that_errs_no_more_than_much_of_the_view_is_not_a_measurement() -> None:
    """The person left: the gate holds background, and twenty cells elsewhere err as much (a
    crowd, moving bands). Capped to the gate's best, they share alpha with it, none stands out."""
    target = a_track_walking_right()
    crowd = {(row, col): 1.0 for row in (0, 1, 6) for col in range(7)}
    focus = gated(errors({(3, 3): 1.0, **crowd}), target)
    assert focus.cell == (3, 3) and not target.is_focused(focus.alpha)


def test_a_lost_or_unstarted_track_leaves_the_views_strongest() -> None:
    error = errors({(3, 3): 3.0, (0, 6): 5.0})
    assert gated(error, TargetFilter(SIZE, SIZE)) is None
    lost = a_track_walking_right()
    for _ in range(lost.config.lost_after):
        lost.update(None, None)
    assert lost.lost and gated(error, lost) is None


def test_the_gates_distances_are_the_ones_the_update_measures_by() -> None:
    target = a_track_walking_right()
    gate = target.config.gate
    # Along the row from the prediction: the last point inside the gate and the last one past it.
    xs = np.arange(100.0, 224.0, 0.5)
    points = np.stack([xs, np.full_like(xs, centre(3, 0)[1])], axis=1)
    distances = target.predicted_distances(points)
    inside = points[np.flatnonzero(distances <= gate - 0.2)[-1]]
    outside = points[np.flatnonzero(distances >= gate + 0.2)[0]]
    taken, refused = copy.deepcopy(target), copy.deepcopy(target)
    taken.update(tuple(inside), focused_alpha())
    refused.update(tuple(outside), focused_alpha())
    assert taken.measured and taken.rejected == target.rejected
    assert not refused.measured and refused.rejected == target.rejected + 1


def test_the_option_is_checked_and_named_in_an_evaluations_record() -> None:
    with pytest.raises(ValueError, match="focus_in_gate is a weight"):
        ControllerConfig(focus_in_gate=-1.0)
    plain = ControllerConfig(steer="focus")
    assert plain.focus_in_gate is None  # the default until measured otherwise
    gate = ControllerConfig(steer="focus", focus_in_gate=0.0)
    assert gate.focus_measurement == f"{plain.focus_measurement}/gate0"
