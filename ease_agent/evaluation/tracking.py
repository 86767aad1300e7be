"""Active tracking by the AD-VAT protocol: an episode ends after 500 steps, or when the reward
has been at or below -0.99 for more than 20 steps in a row (the target is lost); AR is the sum
of the per-step reward over the episode and AL its length."""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

MAX_STEPS = 500
LOST_STEPS = 20
LOST_REWARD = -0.99
EXPECTED_DISTANCE_M = 2.5  # d*: AD-VAT's 250 cm


def tracking_reward(distance: float, bearing: float) -> float:
    """AD-VAT's per-step reward: max(1 - |bearing| / 45 deg - |d - d*| / d*, -1)."""
    return max(1.0 - abs(bearing) / math.radians(45.0)
               - abs(distance - EXPECTED_DISTANCE_M) / EXPECTED_DISTANCE_M, -1.0)


@dataclass(frozen=True)
class EpisodeScore:
    reward: float  # AR of this episode
    length: int  # AL of this episode
    lost: bool  # ended by the lost rule rather than the step limit (or the end of the data)


def split_episodes(rewards: Iterable[float], max_steps: int = MAX_STEPS,
                   lost_steps: int = LOST_STEPS) -> list[EpisodeScore]:
    """Cut a stream of per-step rewards into consecutive AD-VAT episodes and score each. A last,
    unfinished episode is kept (it is what a run shorter than 500 steps has)."""
    episodes, total, length, lost_run = [], 0.0, 0, 0
    for reward in rewards:
        total += reward
        length += 1
        lost_run = lost_run + 1 if reward <= LOST_REWARD else 0
        if lost_run > lost_steps or length >= max_steps:
            episodes.append(EpisodeScore(total, length, lost_run > lost_steps))
            total, length, lost_run = 0.0, 0, 0
    if length:
        episodes.append(EpisodeScore(total, length, False))
    return episodes


@dataclass(frozen=True)
class TrackingSummary:
    ar_mean: float
    ar_std: float
    al_mean: float
    al_std: float
    episodes: int


def summarise(episodes: Sequence[EpisodeScore]) -> TrackingSummary:
    if not episodes:
        raise ValueError("no episodes to summarise")
    rewards = [e.reward for e in episodes]
    lengths = [float(e.length) for e in episodes]
    spread = (lambda xs: statistics.pstdev(xs)) if len(episodes) > 1 else (lambda xs: 0.0)
    return TrackingSummary(statistics.fmean(rewards), spread(rewards), statistics.fmean(lengths),
                           spread(lengths), len(episodes))


def in_view_share(in_view: Sequence[bool]) -> float:
    """The share of frames with the target in view (the paper's real-world "tracking success")."""
    return sum(in_view) / len(in_view) if in_view else 0.0
