"""Active tracking by the AD-VAT protocol: an episode ends after 500 steps, or when the reward
has been at or below -0.99 for more than 20 steps in a row (the target is lost); AR is the sum
of the per-step reward over the episode and AL its length.

`ease eval` scores two horizons of one run: the whole session (60 s, 1800 steps of one camera
frame each: the headline, because a person is followed for a session, not for 17 s) and AD-VAT's
500 steps beside it, taken from the same run's first 500 steps (`prefix_score`)."""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

MAX_STEPS = 500  # AD-VAT's episode
SESSION_STEPS = 1800  # the whole session: 60 s at 30 camera frames per second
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
class Horizon:
    """A horizon the tracking figures are computed over: a name and a number of steps."""

    name: str
    steps: int


def prefix_score(rewards: Sequence[float], steps: int, lost_steps: int = LOST_STEPS) -> EpisodeScore:
    """The episode of at most `steps` steps that a longer run's rewards begin with. The lost rule
    looks only at rewards so far, and a policy and the twin are deterministic for a seed, so this
    is exactly the score of a `steps`-step episode of the same seed and policy: AD-VAT's 500
    steps come from the session's run instead of a second run (tested on real episodes)."""
    if steps < 1:
        raise ValueError(f"a horizon is at least one step, not {steps}")
    episodes = split_episodes(rewards, max_steps=steps, lost_steps=lost_steps)
    return episodes[0] if episodes else EpisodeScore(0.0, 0, False)


def kept_to_the_end(score: EpisodeScore, steps: int) -> bool:
    """The target was followed for the whole horizon: the episode ran its `steps` without being lost."""
    return not score.lost and score.length >= steps


def survival(scores: Sequence[EpisodeScore], steps: int) -> list[float]:
    """The share of episodes still tracking at step k, for k = 0 .. `steps`: an episode ended by
    the lost rule at AL stops counting from step AL on (it was declared lost there, 21 steps after
    the target was last good); the others count to the end."""
    if not scores:
        raise ValueError("no episodes for a survival curve")
    ended = [0] * (steps + 2)
    for score in scores:
        if score.lost:
            ended[min(score.length, steps + 1)] += 1
    share, still = [], len(scores)
    for k in range(steps + 1):
        still -= ended[k]
        share.append(still / len(scores))
    return share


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
