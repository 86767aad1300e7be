"""Scoring policies in AD-VAT episodes: the same seeds give the same episodes."""

from __future__ import annotations

from ease_agent.evaluation.episodes import random_policy, run_episodes


def test_the_same_seeds_give_the_same_scores_and_lengths_follow_the_rule() -> None:
    first = run_episodes(random_policy(1), "room", [5, 6], max_steps=12)
    again = run_episodes(random_policy(1), "room", [5, 6], max_steps=12)
    assert first == again
    assert all(r.score.length == 12 and not r.score.lost for r in first)
    assert all(-12 <= r.score.reward <= 12 and 0 <= r.in_view <= 1 for r in first)
    assert first[0] != first[1]  # different rooms
