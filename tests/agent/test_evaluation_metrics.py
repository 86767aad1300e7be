"""The tracking and boundary metrics, on hand-made inputs with known answers."""

from __future__ import annotations

import math

import pytest

from ease_agent.evaluation.boundaries import RELAXED, STRICT, match, mean_over
from ease_agent.evaluation.tracking import (
    EpisodeScore,
    in_view_share,
    split_episodes,
    summarise,
    tracking_reward,
)


def test_adv_at_reward() -> None:
    assert tracking_reward(2.5, 0.0) == 1.0
    assert tracking_reward(2.5, math.radians(45)) == pytest.approx(0.0)
    assert tracking_reward(10.0, math.pi) == -1.0


def test_episodes_end_at_500_steps_or_after_more_than_20_lost_steps() -> None:
    assert split_episodes([1.0] * 1100) == [EpisodeScore(500.0, 500, False), EpisodeScore(500.0, 500, False),
                                            EpisodeScore(100.0, 100, False)]
    lost = split_episodes([1.0] * 10 + [-1.0] * 21 + [0.5] * 4)
    assert lost[0] == EpisodeScore(10.0 - 21.0, 31, True) and lost[1] == EpisodeScore(2.0, 4, False)
    # Twenty lost steps are not yet lost; the run resets on a good step.
    assert len(split_episodes([-1.0] * 20 + [1.0] + [-1.0] * 20)) == 1


def test_summary_and_in_view() -> None:
    summary = summarise([EpisodeScore(100.0, 500, False), EpisodeScore(300.0, 300, True)])
    assert (summary.ar_mean, summary.ar_std, summary.al_mean, summary.episodes) == (200.0, 100.0, 400.0, 2)
    assert in_view_share([True, True, False, True]) == 0.75
    with pytest.raises(ValueError):
        summarise([])


def test_gebd_greedy_matching() -> None:
    # Each true boundary in order takes the nearest unused prediction.
    score = match(predicted=[10, 12, 50], truth=[11, 40], tolerance=5)
    assert score.hits == 1 and score.precision == pytest.approx(1 / 3) and score.recall == 0.5
    assert match([10, 12, 50], [11, 40], tolerance=10).hits == 2
    # One-to-one: two true boundaries cannot share one prediction.
    assert match([20], [19, 21], tolerance=5).hits == 1
    assert match([], [5], 3).f1 == 0.0 and match([5], [], 3).f1 == 0.0


def test_ranges_average_over_their_tolerances() -> None:
    predicted, truth = [100, 230], [110, 200]
    strict = mean_over(predicted, truth, STRICT)
    relaxed = mean_over(predicted, truth, RELAXED)
    assert strict.f1 == pytest.approx(sum(match(predicted, truth, t).f1 for t in STRICT) / len(STRICT))
    assert relaxed.f1 > strict.f1
    assert list(STRICT)[0] == 2 and list(RELAXED)[-1] == 45
