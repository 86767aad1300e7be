"""Running a policy through AD-VAT episodes in the twin, lock-step, and scoring them. The same
seeds give every policy the same rooms and the same person."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ease_agent.control.controller import EaseController
from ease_agent.evaluation.tracking import EpisodeScore, in_view_share
from sim_twin.env import EaseTrackEnv

#: A policy: reset() before an episode, then an action index for each frame.
Chooser = Callable[[np.ndarray], int]


@dataclass(frozen=True)
class EpisodeResult:
    score: EpisodeScore
    in_view: float  # share of steps with the target in view


def controller_policy(controller: EaseController) -> tuple[Callable[[], None], Chooser]:
    return controller.reset, lambda frame: controller.decide(frame).action


def random_policy(seed: int) -> tuple[Callable[[], None], Chooser]:
    rng = np.random.default_rng(seed)
    return (lambda: None), (lambda frame: int(rng.integers(0, 7)))


def run_episodes(policy: tuple[Callable[[], None], Chooser], scenario: str, seeds: Sequence[int],
                 **env_options: object) -> list[EpisodeResult]:
    reset, choose = policy
    env = EaseTrackEnv(scenario, **env_options)  # type: ignore[arg-type]
    results = []
    try:
        for seed in seeds:
            frame, _ = env.reset(seed=seed)
            reset()
            total, length, in_view = 0.0, 0, []
            while True:
                frame, reward, terminated, truncated, info = env.step(choose(frame))
                total, length = total + reward, length + 1
                in_view.append(bool(info["in_view"]))
                if terminated or truncated:
                    break
            results.append(EpisodeResult(EpisodeScore(total, length, terminated), in_view_share(in_view)))
    finally:
        env.close()
    return results
