"""The tracking and boundary metrics and their intervals, on hand-made inputs with known answers."""

from __future__ import annotations

import math

import pytest

from ease_agent.evaluation.boundary_scores import RELAXED, STRICT, match, mean_over
from ease_agent.evaluation.intervals import t_interval, wilson_interval
from sim_twin.task.tracking import (
    EpisodeScore,
    in_view_share,
    kept_to_the_end,
    prefix_score,
    split_episodes,
    summarise,
    survival,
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


def test_student_t_interval_of_a_known_sample() -> None:
    # 1..5: mean 3, sample variance 2.5, t(0.975, 4) = 2.776445.
    estimate = t_interval([1.0, 2.0, 3.0, 4.0, 5.0])
    half = 2.776445 * math.sqrt(2.5) / math.sqrt(5)
    assert (estimate.mean, estimate.n) == (3.0, 5) and estimate.std == pytest.approx(math.sqrt(2.5))
    assert estimate.low == pytest.approx(3 - half, abs=1e-5)
    assert estimate.high == pytest.approx(3 + half, abs=1e-5)
    # Twenty values: t(0.975, 19) = 2.093024, not the normal 1.96.
    twenty = t_interval([float(k % 2) for k in range(20)])
    assert twenty.high - twenty.mean == pytest.approx(2.093024 * twenty.std / math.sqrt(20), rel=1e-6)
    assert t_interval([4.0, 4.0, 4.0]).as_dict() == {"mean": 4.0, "std": 0.0, "ci95": [4.0, 4.0]}
    assert t_interval([7.0]).as_dict() == {"mean": 7.0, "std": None, "ci95": None}  # no spread from one
    shares = t_interval([1.0, 1.0, 0.9], bounds=(0.0, 1.0))  # a share's interval stops at 1
    assert shares.std is not None and shares.high == 1.0
    assert shares.low == pytest.approx(shares.mean - 4.302653 * shares.std / math.sqrt(3))
    with pytest.raises(ValueError):
        t_interval([])


def test_wilson_interval_of_known_shares() -> None:
    half = wilson_interval(5, 10)
    assert (half.low, half.high) == (pytest.approx(0.2366, abs=1e-4), pytest.approx(0.7634, abs=1e-4))
    none, every = wilson_interval(0, 10), wilson_interval(20, 20)
    assert (none.low, none.high) == (0.0, pytest.approx(0.2775, abs=1e-4))  # not the empty [0, 0]
    assert (every.low, every.high) == (pytest.approx(0.8389, abs=1e-4), 1.0)
    assert wilson_interval(3, 4).as_dict() == {"share": 0.75, "count": 3, "ci95": [0.301, 0.954]}
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_a_prefix_scores_as_the_shorter_episode_would() -> None:
    run = [1.0] * 600
    assert prefix_score(run, 500) == EpisodeScore(500.0, 500, False)
    assert kept_to_the_end(prefix_score(run, 500), 500)
    lost = [1.0] * 10 + [-1.0] * 21 + [1.0] * 5  # lost at step 31
    assert prefix_score(lost, 500) == EpisodeScore(-11.0, 31, True)
    assert not kept_to_the_end(prefix_score(lost, 500), 500)
    assert prefix_score(lost, 20) == EpisodeScore(0.0, 20, False)  # cut before the rule fires: kept
    assert not kept_to_the_end(EpisodeScore(40.0, 40, False), 500)  # a run that stopped short
    with pytest.raises(ValueError):
        prefix_score(run, 0)


def test_survival_counts_episodes_until_they_are_lost() -> None:
    scores = [EpisodeScore(0, 30, True), EpisodeScore(0, 50, True), EpisodeScore(0, 100, False),
              EpisodeScore(0, 100, False)]
    curve = survival(scores, 100)
    assert len(curve) == 101 and curve[0] == curve[29] == 1.0
    assert curve[30] == curve[49] == 0.75 and curve[50] == curve[100] == 0.5
