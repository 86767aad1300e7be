"""Two-stage training in the twin's gymnasium environment, in lock-step.

Stage one (the first `stage_one_steps`) acts at random and trains only the LSTM-Event predictor
(online, every frame, as it always does); from then on the DQN's TD loss trains the Q-network
too, with epsilon decaying from the start of stage two. The reward is the chosen variant's:
intrinsic (`ease`), intrinsic plus the twin's tracking reward (`hybrid`), or the tracking reward
alone (`supervised`); episodes are scored by AD-VAT's rule whatever the variant.

Checkpoints: `agent.pt` (what `ease agent` and `ease sim` load) and `resume.pt` (the learner's
and predictor's optimisers, counters and random states) every `checkpoint_every` steps and at
the end. The replay buffer is not saved (1.5 GB at the paper's size): a resumed run refills it
from its own new experience before it learns again.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from ease_agent import checkpoint
from ease_agent.control.dqn import DqnConfig, DqnLearner, UpdateStats, epsilon
from ease_agent.control.primitives import PrimitiveConfig
from ease_agent.control.replay import NO_ACTION
from ease_agent.control.reward import VARIANTS, reward
from ease_agent.optim import load_optimiser_state
from ease_agent.perception.pipeline import Perception, PerceptionConfig, PerceptionResult
from sim_twin.registration import register_environments

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainConfig:
    variant: str = "ease"
    scenario: str = "room"
    steps: int = 300_000
    stage_one_steps: int = 50_000
    update_every: int = 4  # environment steps per learner update
    checkpoint_every: int = 10_000
    calibration_frames: int = 64  # twin frames for the random encoder's batch-norm statistics
    seed: int = 0
    device: str = "cpu"
    width: int = 224
    height: int = 224
    dqn: DqnConfig = field(default_factory=DqnConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    primitives: PrimitiveConfig = field(default_factory=PrimitiveConfig)
    #: Extra keyword arguments for the environment (for example a test's fixed target).
    env_options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown variant {self.variant!r}; choose one of {', '.join(VARIANTS)}")
        if not 0 <= self.stage_one_steps <= self.steps:
            raise ValueError("stage one must fit within the run: 0 <= stage_one_steps <= steps")


@dataclass
class Progress:
    step: int = 0
    episode: int = 0
    episode_scores: list[tuple[float, int]] = field(default_factory=list)  # (AR, AL) per finished episode
    last_update: UpdateStats | None = None
    seconds: float = 0.0

    def recent_ar(self, n: int = 10) -> float | None:
        scores = self.episode_scores[-n:]
        return sum(s[0] for s in scores) / len(scores) if scores else None


class Trainer:
    def __init__(self, config: TrainConfig, out: Path) -> None:
        self.config, self.out = config, out
        register_environments()
        self.env = gym.make(f"EaseTrack-{config.scenario.capitalize()}-v0", width=config.width,
                            height=config.height, primitives=config.primitives.primitives(),
                            **config.env_options).unwrapped
        torch.manual_seed(config.seed)
        self.perception = Perception(config.perception)
        self.learner = DqnLearner(config.dqn, config.device)
        self.policy = self.learner.policy()
        self.progress = Progress()
        self._calibrated = False

    # -- state ------------------------------------------------------------------------------

    def calibrate(self) -> int:
        """Batch-norm statistics for a random encoder, from frames of random episodes."""
        if self.config.perception.encoder.weights != "random" or self.config.calibration_frames <= 0:
            return 0
        frames, rng = [], np.random.default_rng(self.config.seed + 1)
        frame, _ = self.env.reset(seed=self.config.seed + 1)
        while len(frames) < self.config.calibration_frames:
            frames.append(frame)
            frame, _, terminated, truncated, _ = self.env.step(int(rng.integers(0, self.env.action_space.n)))
            if terminated or truncated:
                frame, _ = self.env.reset()
        self._calibrated = True
        return self.perception.calibrate(frames)

    def save(self) -> Path:
        info = {"variant": self.config.variant, "scenario": self.config.scenario, "steps": self.progress.step,
                "stage_one_steps": self.config.stage_one_steps, "seconds": round(self.progress.seconds, 1),
                "episodes": len(self.progress.episode_scores), "seed": self.config.seed,
                "recent_AR": self.progress.recent_ar()}
        model = checkpoint.AgentModel(self.perception, self.learner.online, self.config.primitives, info)
        checkpoint.save(self.out / "agent.pt", model, compact=True)
        torch.save({"learner": self.learner.state_dict(),
                    "predictor": self.perception.predictor.model.state_dict(),
                    "predictor_optimiser": self.perception.predictor.optimiser.state_dict(),
                    "encoder_batchnorm": checkpoint.batchnorm_buffers(self.perception),
                    "progress": asdict(self.progress) | {"last_update": None},
                    "config": {"variant": self.config.variant, "scenario": self.config.scenario},
                    "rng": self.learner.rng.bit_generator.state}, self.out / "resume.pt")
        return self.out / "agent.pt"

    def resume(self) -> None:
        path = self.out / "resume.pt"
        if not path.is_file():
            raise checkpoint.CheckpointError(f"nothing to resume: {path} does not exist")
        state = torch.load(path, map_location="cpu", weights_only=False)
        if state["config"] != {"variant": self.config.variant, "scenario": self.config.scenario}:
            raise checkpoint.CheckpointError(f"{path} is a {state['config']} run, not "
                                             f"{self.config.variant} in {self.config.scenario}")
        self.learner.load_state_dict(state["learner"])
        self.perception.predictor.model.load_state_dict(state["predictor"])
        load_optimiser_state(self.perception.predictor.optimiser, state["predictor_optimiser"])
        self.perception.encoder.net.load_state_dict(state["encoder_batchnorm"], strict=False)
        progress = state["progress"]
        self.progress = Progress(progress["step"], progress["episode"],
                                 [tuple(s) for s in progress["episode_scores"]], None, progress["seconds"])
        self.learner.rng.bit_generator.state = state["rng"]
        self._calibrated = True

    # -- the loop ---------------------------------------------------------------------------

    def _observe(self, frame: np.ndarray) -> tuple[PerceptionResult, torch.Tensor]:
        result = self.perception.step(frame)
        return result, result.alpha

    def _focus(self, result: PerceptionResult) -> tuple[float, float]:
        """u_t; the image centre while perception has none yet (no intrinsic reward or penalty)."""
        c = self.config
        return result.attention.point if result.attention is not None else (c.width / 2, c.height / 2)

    def _reward(self, result: PerceptionResult, tracking_reward: float) -> float:
        c = self.config
        return reward(c.variant, self._focus(result), c.width, c.height, tracking_reward=tracking_reward)

    def _start_episode(self, seed: int | None) -> tuple[PerceptionResult, torch.Tensor]:
        frame, _ = self.env.reset(seed=seed)
        self.perception.reset()
        self.policy.reset()
        return self._observe(frame)

    def run(self, on_step: Callable[[Progress, dict[str, float]], None] | None = None) -> Path:
        c = self.config
        if not self._calibrated:
            self.calibrate()
        first_seed = c.seed + 1000 * (self.progress.episode + 1)
        result, alpha = self._start_episode(first_seed)
        episode_return = episode_tracking = 0.0
        episode_length = 0
        started = time.monotonic() - self.progress.seconds
        while self.progress.step < c.steps:
            into_td = self.progress.step - c.stage_one_steps
            action = self.policy.act(result.features, alpha, explore=epsilon(c.dqn, into_td))
            frame, tracking, terminated, truncated, _ = self.env.step(action)
            next_result, next_alpha = self._observe(frame)
            r = self._reward(next_result, tracking)
            self.learner.replay.add(result.features, alpha, action, r, terminated, self.progress.episode)
            episode_return += r
            episode_tracking += tracking
            episode_length += 1
            self.progress.step += 1
            if terminated or truncated:
                self.learner.replay.add(next_result.features, next_alpha, NO_ACTION, 0.0, False,
                                        self.progress.episode)
                self.progress.episode_scores.append((episode_tracking, episode_length))
                self.progress.episode += 1
                episode_return = episode_tracking = 0.0
                episode_length = 0
                result, alpha = self._start_episode(None)
            else:
                result, alpha = next_result, next_alpha
            if into_td >= 0 and self.progress.step % c.update_every == 0 and self.learner.ready():
                self.progress.last_update = self.learner.update()
            self.progress.seconds = time.monotonic() - started
            if self.progress.step % c.checkpoint_every == 0:
                self.save()
            if on_step is not None:
                focus_x, focus_y = self._focus(next_result)
                on_step(self.progress, {
                    "reward": r, "tracking": tracking, "focus_x": focus_x, "focus_y": focus_y,
                    "epsilon": epsilon(c.dqn, into_td + 1), "error": next_result.error or 0.0})
        return self.save()

    def close(self) -> None:
        self.env.close()
