"""Scoring policies in AD-VAT episodes: the same seeds give the same episodes, a trace holds
what the metrics need, and a session's first 500 steps score as a 500-step episode."""

from __future__ import annotations

from typing import Any

import numpy as np

from ease_agent.evaluation.baselines import OraclePid, RandomPolicy
from ease_agent.evaluation.episodes import run_episodes
from ease_agent.evaluation.results import horizon_score
from ease_agent.evaluation.runner import EvalConfig
from sim_twin.env import EaseTrackEnv
from sim_twin.task.primitives import INDEX
from sim_twin.task.tracking import MAX_STEPS, SESSION_STEPS, prefix_score


def test_the_same_seeds_give_the_same_scores_and_lengths_follow_the_rule() -> None:
    first = run_episodes(RandomPolicy(1), "room", [5, 6], max_steps=12)
    again = run_episodes(RandomPolicy(1), "room", [5, 6], max_steps=12)
    assert [t.score for t in first] == [t.score for t in again]
    assert [t.robot for t in first] == [t.robot for t in again]
    assert all(t.score.length == 12 and not t.score.lost for t in first)
    assert all(-12 <= t.score.reward <= 12 and 0 <= t.in_view_share <= 1 for t in first)
    assert first[0].score != first[1].score  # different rooms
    trace = first[0]
    assert trace.frames == 13 and len(trace.actions) == len(trace.rewards) == 12
    assert len(trace.robot) == len(trace.target) == len(trace.in_view) == 13
    assert trace.score.reward == sum(trace.rewards) and trace.errors is None


def test_the_first_500_steps_of_a_session_score_as_a_500_step_episode() -> None:
    # AD-VAT's figures are read off the session's run (`prefix_score`) instead of a second run:
    # that holds because the twin and a deterministic policy repeat themselves for a seed and the
    # lost rule looks only at the past. The oracle is not lost in 500 steps (the cut at 500 is the
    # step limit's); spinning on the spot loses the person within a turn (the cut is the lost rule's).
    ends = []
    for policy, seed in ((OraclePid, 2), (_Spin, 2)):
        short = run_episodes(policy(), "room", [seed], max_steps=MAX_STEPS)[0]
        longer = run_episodes(policy(), "room", [seed], max_steps=MAX_STEPS + 60)[0]
        assert prefix_score(longer.rewards, MAX_STEPS) == short.score
        assert horizon_score(longer, MAX_STEPS) == (short.score, short.in_view_share)
        ends.append((short.score.length, short.score.lost, longer.score.length))
    (oracle_length, oracle_lost, oracle_longer), (spin_length, spin_lost, _) = ends
    assert (oracle_length, oracle_lost, oracle_longer) == (MAX_STEPS, False, MAX_STEPS + 60)
    assert spin_lost and spin_length < MAX_STEPS


def test_a_policy_that_never_looks_runs_unrendered_and_meets_the_same_episode() -> None:
    # The oracle acts on the truth: its episodes skip the render (two thirds of their time).
    # The physics, the people and the truth must be exactly those of a rendered run.
    assert OraclePid.needs_frames is False and _Spin.needs_frames is True
    unrendered = run_episodes(OraclePid(), "hard", [3], max_steps=150)[0]
    rendered = run_episodes(_Looking(), "hard", [3], max_steps=150)[0]
    assert unrendered.rewards == rendered.rewards and unrendered.robot == rendered.robot
    assert unrendered.target == rendered.target and unrendered.in_view == rendered.in_view
    assert any(a != unrendered.actions[0] for a in unrendered.actions)  # it steered
    for observe in (False, True):
        env = EaseTrackEnv("room", observe=observe)
        try:
            frame, _ = env.reset(seed=0)
            assert frame.shape == (224, 224, 3) and (frame.max() > 0) == observe  # black when not rendered
        finally:
            env.close()


class _Looking(OraclePid):
    """The oracle, with the camera rendered all the same."""

    needs_frames = True


class _Spin:
    """Always turns left: the person is behind the robot for half of every 12 s turn."""

    name = "spin"
    needs_frames = True

    def begin(self, frame: np.ndarray, info: dict[str, Any]) -> None:
        pass

    def act(self, frame: np.ndarray, info: dict[str, Any]) -> int:
        return INDEX["turn_left"]


def test_the_headline_is_the_whole_session_with_advat_beside_it() -> None:
    config = EvalConfig(policies=("stop",))
    assert config.episodes == 20 and config.frames == SESSION_STEPS == 1800
    assert [(h.name, h.steps) for h in config.horizons()] == [("session", 1800), ("advat", MAX_STEPS)]
    assert [h.steps for h in EvalConfig(policies=("stop",), frames=60).horizons()] == [60, 60]
    assert config.seeds() == EvalConfig(policies=("oracle_pid",)).seeds() == list(range(20))
