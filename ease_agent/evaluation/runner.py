"""Episodes for many policies and scenarios, in parallel: one job per (policy, scenario, episode),
each in a spawned worker process (never forked: a worker builds its own pybullet and torch), all
lock-step. Every policy meets the same episode seeds, so they face the same rooms and people.

Each episode runs for the whole session (`frames` steps, 1800 = 60 s) unless the target is lost;
AD-VAT's 500-step score is read off the same run's first 500 steps (`tracking.prefix_score`), so
no second run is needed."""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import multiprocessing
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ease_agent.evaluation.episodes import EpisodeTrace, run_episodes
from ease_agent.evaluation.policies import POLICIES, make_policy, policy_model
from ease_agent.evaluation.store import Key
from ease_agent.spawning import ctrl_c_deaf_spawn
from sim_twin.scenarios import SCENARIOS, Scenario
from sim_twin.task.tracking import MAX_STEPS, SESSION_STEPS, Horizon

#: A worker is one core: numpy's OpenBLAS (which reads this when numpy loads, so it is set before
#: the spawn) and OpenCV get one thread each, as torch does; otherwise each of N workers may
#: start a thread per core for its larger matrix products and images.
WORKER_ENVIRONMENT = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


@dataclass(frozen=True)
class EvalConfig:
    policies: tuple[str, ...] = POLICIES
    scenarios: tuple[str, ...] = ("room",)
    #: Per policy and scenario; the headline's intervals want at least 20. The same seeds for all.
    episodes: int = 20
    seed: int = 0
    frames: int = SESSION_STEPS  # steps per episode, one camera frame each: the whole 60 s session
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    checkpoints: dict[str, Path] = field(default_factory=dict)
    #: Scenarios from files (`--scenario-file`), which `scenarios` may name beside the built-in ones.
    extra_scenarios: tuple[Scenario, ...] = ()

    def __post_init__(self) -> None:
        unknown = [p for p in self.policies if p not in POLICIES]
        if unknown:
            raise ValueError(f"unknown policies {unknown}; known: {', '.join(POLICIES)}")
        clashing = [s.name for s in self.extra_scenarios if s.name in SCENARIOS]
        if clashing:
            raise ValueError(f"scenario file(s) named {clashing}: a built-in scenario has that name; rename "
                             "the file's")
        known = [*SCENARIOS, *(s.name for s in self.extra_scenarios)]
        unknown = [s for s in self.scenarios if s not in known]
        if unknown:
            raise ValueError(f"unknown scenarios {unknown}; known: {', '.join(known)}")
        if self.episodes < 1 or self.frames < 1 or self.workers < 1:
            raise ValueError("episodes, frames and workers must be at least 1")

    def seeds(self) -> list[int]:
        return [self.seed * 1000 + k for k in range(self.episodes)]

    def horizons(self) -> tuple[Horizon, Horizon]:
        """The session (the headline) and AD-VAT's 500 steps; a run shorter than 500 steps has
        no 500-step prefix, so there both horizons are the whole run."""
        return Horizon("session", self.frames), Horizon("advat", min(MAX_STEPS, self.frames))

    def as_dict(self) -> dict[str, Any]:
        return {"policies": list(self.policies), "scenarios": list(self.scenarios), "episodes": self.episodes,
                "seed": self.seed, "seeds": self.seeds(), "frames": self.frames,
                "horizons": {h.name: h.steps for h in self.horizons()},
                "checkpoints": {k: str(v) for k, v in self.checkpoints.items()}}


@dataclass(frozen=True)
class Job:
    policy: str
    scenario: str
    seed: int
    max_steps: int
    checkpoints: dict[str, Path]
    spec: Scenario | None = None  # a scenario from a file (the workers cannot look it up by name)
    #: The policy's model, by `policies.policy_model` (None: a baseline).
    model: str | None = None

    @property
    def key(self) -> Key:
        """What the episode store knows it by."""
        return self.policy, self.scenario, self.seed, self.max_steps


def run_job(job: Job) -> EpisodeTrace:
    """One episode in this process (a worker's entry point), with the seconds it took."""
    started = time.monotonic()
    if multiprocessing.parent_process() is not None:  # a worker: one core (see WORKER_ENVIRONMENT)
        import cv2

        cv2.setNumThreads(1)
    policy = make_policy(job.policy, job.seed, job.checkpoints, threads=1)
    trace = run_episodes(policy, job.spec or job.scenario, [job.seed], max_steps=job.max_steps)[0]
    return dataclasses.replace(trace, seconds=time.monotonic() - started)


def jobs(config: EvalConfig) -> list[Job]:
    files = {s.name: s for s in config.extra_scenarios}
    models = {p: policy_model(p, config.checkpoints) for p in config.policies}
    return [Job(p, s, seed, config.frames, dict(config.checkpoints), files.get(s), models[p])
            for p in config.policies for s in config.scenarios for seed in config.seeds()]


def run_all(config: EvalConfig, done: Callable[[EpisodeTrace], None],
            skip: frozenset[Key] = frozenset()) -> None:
    """Every job but those in `skip` (episodes already held); `done` gets each trace as it
    finishes (the store keeps its record). No trace is kept here: a table's 800 traces, with
    their per-frame lists and keyframe images, would all sit in memory to the end."""
    todo = [job for job in jobs(config) if job.key not in skip]
    if config.workers == 1:
        for job in todo:
            done(run_job(job))
        return
    # The workers leave Ctrl-C (sent to the whole process group) to this process, which ends them
    # itself (_abandon); each raising its own KeyboardInterrupt printed tracebacks over the sentence.
    with concurrent.futures.ProcessPoolExecutor(config.workers, mp_context=ctrl_c_deaf_spawn()) as pool:
        with _environment(WORKER_ENVIRONMENT):  # the workers start on these submits
            futures = [pool.submit(run_job, job) for job in todo]
        try:
            for future in concurrent.futures.as_completed(futures):
                done(future.result())
        except BaseException:
            _abandon(pool)
            raise


def _abandon(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Stop at once on Ctrl-C, SIGTERM or a failed episode: the queued jobs cancelled and the running
    episodes' workers terminated (what they had done is not kept; every finished episode already
    is). Left to the pool's own exit, it waited for the running episodes (a minute or more) and,
    when a worker died meanwhile, raised InvalidStateError over the cancelled futures."""
    pool.shutdown(wait=False, cancel_futures=True)
    workers = multiprocessing.active_children()  # the pool's workers are this process's only children
    for worker in workers:
        worker.terminate()
    for worker in workers:
        worker.join(5)


@contextlib.contextmanager
def _environment(values: dict[str, str]) -> Iterator[None]:
    """These environment variables set for what starts inside, as they were afterwards."""
    before = {name: os.environ.get(name) for name in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for name, value in before.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
