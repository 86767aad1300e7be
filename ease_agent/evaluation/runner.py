"""Episodes for many policies and scenarios, in parallel: one job per (policy, scenario, episode),
each in a spawned worker process (never forked: a worker builds its own pybullet and torch), all
lock-step. Every policy meets the same episode seeds, so they face the same rooms and people."""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ease_agent.evaluation.episodes import EpisodeTrace, run_episodes
from ease_agent.evaluation.policies import POLICIES, make_policy
from sim_twin.scenarios import SCENARIOS


@dataclass(frozen=True)
class EvalConfig:
    policies: tuple[str, ...] = POLICIES
    scenarios: tuple[str, ...] = ("room",)
    episodes: int = 10
    seed: int = 0
    max_steps: int = 500  # AD-VAT's episode length
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    checkpoints: dict[str, Path] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = [p for p in self.policies if p not in POLICIES]
        if unknown:
            raise ValueError(f"unknown policies {unknown}; known: {', '.join(POLICIES)}")
        unknown = [s for s in self.scenarios if s not in SCENARIOS]
        if unknown:
            raise ValueError(f"unknown scenarios {unknown}; known: {', '.join(SCENARIOS)}")
        if self.episodes < 1 or self.max_steps < 1 or self.workers < 1:
            raise ValueError("episodes, max_steps and workers must be at least 1")

    def seeds(self) -> list[int]:
        return [self.seed * 1000 + k for k in range(self.episodes)]

    def as_dict(self) -> dict[str, Any]:
        return {"policies": list(self.policies), "scenarios": list(self.scenarios), "episodes": self.episodes,
                "seed": self.seed, "seeds": self.seeds(), "max_steps": self.max_steps,
                "checkpoints": {k: str(v) for k, v in self.checkpoints.items()}}


@dataclass(frozen=True)
class Job:
    policy: str
    scenario: str
    seed: int
    max_steps: int
    checkpoints: dict[str, Path]


def run_job(job: Job) -> EpisodeTrace:
    """One episode in this process (a worker's entry point)."""
    policy = make_policy(job.policy, job.seed, job.checkpoints, threads=1)
    return run_episodes(policy, job.scenario, [job.seed], max_steps=job.max_steps)[0]


def jobs(config: EvalConfig) -> list[Job]:
    return [Job(p, s, seed, config.max_steps, dict(config.checkpoints))
            for p in config.policies for s in config.scenarios for seed in config.seeds()]


def run_all(config: EvalConfig,
            done: Callable[[EpisodeTrace], None] = lambda trace: None) -> list[EpisodeTrace]:
    """Every job, in the order `jobs` lists them; `done` is called as each finishes (progress)."""
    todo = jobs(config)
    if config.workers == 1:
        traces = []
        for job in todo:
            traces.append(run_job(job))
            done(traces[-1])
        return traces
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(config.workers, mp_context=context) as pool:
        futures = {pool.submit(run_job, job): index for index, job in enumerate(todo)}
        results: dict[int, EpisodeTrace] = {}
        try:
            for future in concurrent.futures.as_completed(futures):
                results[futures[future]] = future.result()
                done(results[futures[future]])
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    return [results[i] for i in range(len(todo))]
