"""Scoring policies in AD-VAT episodes: the same seeds give the same episodes, and a trace holds
what the metrics need."""

from __future__ import annotations

from ease_agent.evaluation.baselines import RandomPolicy
from ease_agent.evaluation.episodes import run_episodes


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
