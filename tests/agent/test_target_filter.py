"""The Kalman filter on the focus point: smoothing, and carrying it through an occlusion."""

from __future__ import annotations

import numpy as np
import torch

from ease_agent.control.target_filter import TargetFilter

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
