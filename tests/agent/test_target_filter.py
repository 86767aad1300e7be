"""The Kalman filter on the focus point: smoothing, and carrying it through an occlusion."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from filterpy.common import Q_discrete_white_noise

from ease_agent.control.target_filter import TargetFilter, TargetFilterConfig

UNIFORM = torch.full((7, 7), 1 / 49)


def peaked(col: int) -> torch.Tensor:
    alpha = torch.full((7, 7), 0.2 / 48)
    alpha[3, col] = 0.8
    return alpha


def test_noisy_measurements_are_smoothed() -> None:
    rng = np.random.default_rng(0)
    target = TargetFilter(224, 224)
    raw_errors, filtered_errors = [], []
    for i in range(90):
        true_x = 40 + 1.5 * i
        measured = (true_x + rng.normal(0, 12), 112 + rng.normal(0, 12))
        point = target.update(measured, peaked(3))
        if i > 20:
            raw_errors.append(abs(measured[0] - true_x))
            filtered_errors.append(abs(point[0] - true_x))
    assert np.mean(filtered_errors) < 0.7 * np.mean(raw_errors)


def test_the_focus_point_is_carried_through_a_short_occlusion() -> None:
    target = TargetFilter(224, 224)
    speed = 3.0  # px per frame, moving right
    for i in range(30):
        target.update((50 + speed * i, 112), peaked(3))
    assert target.velocity[0] > 60  # px/s
    last_seen = target.point[0]
    for _ in range(10):  # alpha diffuse: the person is behind something
        point = target.update(None, UNIFORM)
    truth = 50 + speed * 39
    assert point[0] > last_seen + 15  # it kept moving the way the target went
    assert abs(point[0] - truth) < 20
    assert target.lost
    # When the target reappears the filter takes it up again.
    target.update((truth + speed, 112), peaked(5))
    assert not target.lost


def test_a_diffuse_alpha_is_not_a_measurement() -> None:
    target = TargetFilter(224, 224)
    assert not target.is_focused(UNIFORM) and target.is_focused(peaked(0))
    target.update((10.0, 10.0), UNIFORM)
    assert target.point == (112.0, 112.0) and not target.started


def test_a_track_starts_only_on_a_focus_that_persists() -> None:
    """`confirm_after`: a one-frame focus (the first frames' noise, a pitch band) starts nothing;
    five measurements close together start the track where they are. The default starts on the
    first, as before."""
    confirming = TargetFilter(224, 224, TargetFilterConfig(confirm_after=5))
    first = TargetFilter(224, 224)
    for target in (confirming, first):
        target.update((20.0, 30.0), peaked(0))  # a spurious first focus, far from the person
    assert first.started and abs(first.point[0] - 20.0) < 1 and not confirming.started
    for i in range(4):
        confirming.update((150.0 + 2 * i, 110.0), peaked(5))
        assert not confirming.started  # 1, 2, 3 then 4 measurements of the person
    confirming.update((158.0, 110.0), peaked(5))
    assert confirming.started and abs(confirming.point[0] - 155.0) < 8 and confirming.takeovers == 0
    scattered = TargetFilter(224, 224, TargetFilterConfig(confirm_after=3))
    for x in (20.0, 120.0, 200.0, 60.0, 160.0):  # never twice in one place
        scattered.update((x, 100.0), peaked(3))
    assert not scattered.started


def run_on_two_spots(config: TargetFilterConfig, background_every: int) -> TargetFilter:
    """60 frames started on a background spot, which the focus is on every `background_every`-th
    frame after; on the person (walking right) in the others."""
    target = TargetFilter(224, 224, config)
    for i in range(60):
        measured = (30.0, 100.0) if i % background_every == 0 else (170.0 + 0.5 * i, 110.0)
        target.update(measured, peaked(3))
    return target


def test_a_focus_the_gate_keeps_refusing_in_one_place_takes_the_track_over() -> None:
    """Started on the background, the gate refuses the person for good (the office failure,
    docs/control.md); with `takeover_after` the refused measurements that persist in one place,
    more often than the track's own, restart the track on them, and the background (now the
    refused one, less often) does not take it back. Without the option the track stays on the
    background; with two spots measured equally often, the track does not trade places."""
    stuck = run_on_two_spots(TargetFilterConfig(), background_every=3)
    assert abs(stuck.point[0] - 30.0) < 10 and stuck.rejected >= 30 and stuck.takeovers == 0
    taken = run_on_two_spots(TargetFilterConfig(takeover_after=8), background_every=3)
    assert taken.takeovers == 1 and abs(taken.point[0] - 199.5) < 20
    even = run_on_two_spots(TargetFilterConfig(takeover_after=8), background_every=2)
    assert even.takeovers == 0 and abs(even.point[0] - 30.0) < 10
    with pytest.raises(ValueError, match="confirm_after"):
        TargetFilterConfig(confirm_after=0)
    with pytest.raises(ValueError, match="takeover_after"):
        TargetFilterConfig(takeover_after=-1)


def run_lost_then_seen_elsewhere(config: TargetFilterConfig) -> TargetFilter:
    """A track on a person walking right at x 100-145; one outlier frame far off; then 10 frames
    with no focus (they are out of sight: the track is lost, its prediction drifts right); then
    the person is seen at x 30 for 20 frames, far outside where the track predicts."""
    target = TargetFilter(224, 224, config)
    for i in range(30):
        target.update((100.0 + 1.5 * i, 112.0), peaked(3))
        if i == 20:
            target.update((10.0, 20.0), peaked(0))  # one outlier: refused, whatever the option
            assert target.restarts == 0 and target.rejected == 1
    for _ in range(10):
        target.update(None, UNIFORM)
    assert target.lost
    for _ in range(20):
        target.update((30.0, 112.0), peaked(1))
    return target


def test_a_lost_track_restarts_on_the_next_focus() -> None:
    """Without `restart_when_lost` (the default before) a lost track keeps gating around the
    place it predicts and refuses the person seen anywhere else until its uncertainty has grown
    enough (here 8 frames; in the closed loop
    most losses had the focus on the person and the track elsewhere, refusing 80-90 % of frames,
    `benchmarks/measure_loss_causes.py`). With it (the default now) the first focus after the
    loss restarts the track there."""
    stuck = run_lost_then_seen_elsewhere(TargetFilterConfig(restart_when_lost=False))
    assert stuck.restarts == 0 and stuck.rejected >= 1 + 6
    restarted = run_lost_then_seen_elsewhere(TargetFilterConfig())
    assert restarted.restarts == 1 and restarted.rejected == 1
    assert abs(restarted.point[0] - 30.0) < 3 and not restarted.lost
    restarted.reset()
    assert restarted.restarts == 0 and not restarted.started


def test_a_slow_row_follows_a_rising_focus_more_slowly_and_a_column_as_before() -> None:
    """`row_acceleration_std_px`: a focus dragged up the image (a nearer passer-by's chest) moves
    the track's row less than by default; the column's motion is followed exactly as before."""

    def after_drift(config: TargetFilterConfig, step: tuple[float, float]) -> tuple[float, float]:
        target = TargetFilter(224, 224, config)
        for _ in range(30):  # at rest first
            target.update((112.0, 112.0), peaked(3))
        x, y = 112.0, 112.0
        for _ in range(15):
            x, y = x + step[0], y + step[1]
            point = target.update((x, y), peaked(3))
        return point

    default, slow_row = TargetFilterConfig(), TargetFilterConfig(row_acceleration_std_px=100.0)
    rising = 112.0 - 15 * 4.0  # where the focus ends, 4 px a frame up
    lag_default = after_drift(default, (0.0, -4.0))[1] - rising
    lag_slow = after_drift(slow_row, (0.0, -4.0))[1] - rising
    assert lag_slow > lag_default + 5.0 and lag_default > 0
    assert after_drift(default, (4.0, 0.0)) == pytest.approx(after_drift(slow_row, (4.0, 0.0)))
    # Without it the filter's noise is filterpy's white acceleration on both axes, as before.
    before = Q_discrete_white_noise(dim=2, dt=default.dt, var=default.acceleration_std_px**2, block_size=2,
                                    order_by_dim=False)
    np.testing.assert_allclose(TargetFilter(224, 224).kf.Q, before)
