"""Two-stage training in the twin's gymnasium environments.

Stage one (the first `stage_one_steps`) acts at random and trains only the LSTM-Event predictor
(online, every frame, as it always does); from then on the DQN's TD loss trains the Q-network
too, with epsilon decaying from the start of stage two. The reward is the chosen variant's:
intrinsic (`ease`), intrinsic plus the twin's tracking reward (`hybrid`), or the tracking reward
alone (`supervised`); episodes are scored by AD-VAT's rule whatever the variant.

Steps are camera frames throughout (the run's length, stage one, epsilon's decay, the update
period, checkpoints), so a run with `action_repeat` k makes a k-th of the decisions in the same
frames. `environments` twin environments run at once, each in its own process with the frozen
encoder (`feature_env.py`): while they render and encode the next frames the learner replays
and learns. The predictor and the Q-network are one set of weights for all of them; each
environment has its own recurrent states and episodes.

Checkpoints: `agent.pt` (what `ease agent` and `ease sim` load) and `resume.pt` (the learner's
and predictor's optimisers, counters and random states) every `checkpoint_every` steps and at
the end, with the run's training curve (`curve.csv`, `curve.png`: `curve.py`). The replay buffer
is not saved (1.5 GB at the paper's size): a resumed run refills it from its own new experience
before it learns again.
"""

from __future__ import annotations

import itertools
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
from ease_agent.control.dqn import DqnConfig, DqnLearner, QPolicy, UpdateStats, epsilon
from ease_agent.control.replay_buffer import NO_ACTION
from ease_agent.control.reward import VARIANTS, reward
from ease_agent.optim import load_optimiser_state
from ease_agent.perception.pipeline import Perception, PerceptionConfig, PerceptionResult
from ease_agent.training import curve
from ease_agent.training.feature_env import FeatureEnvSpec, InTurnVectorEnv, feature_envs, frames_of
from sim_twin.env import EaseTrackEnv
from sim_twin.task.primitives import PrimitiveConfig

log = logging.getLogger(__name__)
#: Called after every frame with the progress and that frame's reward, focus, epsilon and L_E.
OnStep = Callable[["Progress", dict[str, float]], None]


@dataclass(frozen=True)
class TrainConfig:
    variant: str = "ease"
    scenario: str = "room"
    steps: int = 300_000  # camera frames
    stage_one_steps: int = 50_000
    #: Frames per learner update: one every 4 decisions at the default decision period (the
    #: paper's SB3 `train_freq` of 4 agent steps, with Atari's 4-frame skip).
    update_every: int = 16
    checkpoint_every: int = 10_000
    calibration_frames: int = 64  # twin frames for the random encoder's batch-norm statistics
    seed: int = 0
    device: str = "cpu"
    width: int = 224
    height: int = 224
    #: Frames each decision's primitive is held; perception still runs on every frame. 4: with
    #: the updates per decision kept, a decision every 4th frame learnt no worse than one every
    #: frame in the same frames (within the seeds' spread), at 1.5x the frames per second
    #: (docs/control.md, "How often the agent decides"); 1: every frame.
    action_repeat: int = 4
    #: Twin environments stepped together, each with its own episodes.
    environments: int = 2
    #: Each environment (and its encoder) in a spawned process of its own; False: all in this
    #: one, in turn (for tests; it overlaps nothing).
    environment_processes: bool = True
    #: The environments step in this many groups, in turn: while the learner perceives one
    #: group's frames and decides its next actions, the other groups render and encode theirs.
    #: 1: all step together, and all wait while the learner perceives every one of them.
    environment_groups: int = 2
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
        if min(self.action_repeat, self.environments, self.update_every, self.environment_groups) < 1:
            raise ValueError("action_repeat, environments, update_every and environment_groups must be at "
                             "least 1")

    @property
    def groups(self) -> int:
        """The environment groups that step in turn (no more than there are environments)."""
        return min(self.environment_groups, self.environments)


@dataclass
class Progress:
    step: int = 0  # frames
    episode: int = 0
    #: (AR, AL, the step it ended at) per finished episode: the run's curve (`curve.py`).
    episode_scores: list[tuple[float, int, int]] = field(default_factory=list)
    last_update: UpdateStats | None = None
    seconds: float = 0.0
    decisions: int = 0

    def recent_ar(self, n: int = 10) -> float | None:
        scores = self.episode_scores[-n:]
        return sum(s[0] for s in scores) / len(scores) if scores else None


@dataclass
class Stream:
    """One environment's side of the learner: its perception and policy states, the decision in
    flight and the episode so far."""

    index: int  # the environment's, and its ring in the replay
    perception: Perception
    policy: QPolicy
    result: PerceptionResult | None = None  # the latest frame's
    action: int = NO_ACTION  # the decision in flight, taken on `decided`
    decided: PerceptionResult | None = None
    episode: int = -1  # the replay's episode id
    tracking: float = 0.0  # AR so far
    frames: int = 0  # AL so far
    restarting: bool = False  # the episode ended: the environment resets at the next step


class Trainer:
    def __init__(self, config: TrainConfig, out: Path) -> None:
        self.config, self.out = config, out
        torch.manual_seed(config.seed)
        self.perception = Perception(config.perception)
        self.learner = DqnLearner(config.dqn, config.device, streams=config.environments)
        self.policy = self.learner.policy()
        self.streams = [Stream(0, self.perception, self.policy)] + [
            Stream(index, self.perception.stream(), self.learner.policy())
            for index in range(1, config.environments)]
        self.progress = Progress()
        #: One vector environment per group of streams (`TrainConfig.environment_groups`).
        self.envs: list[gym.vector.AsyncVectorEnv | InTurnVectorEnv] = []
        self._calibrated = False
        self._episode_ids = itertools.count()
        self._frames_to_update = 0
        self._saved_at = 0
        self._in_flight: set[int] = set()  # the groups whose step was sent and not yet taken

    # -- state ------------------------------------------------------------------------------

    def tracking_env(self) -> gym.Env:
        c = self.config
        return EaseTrackEnv(c.scenario, width=c.width, height=c.height, primitives=c.primitives.primitives(),
                            **c.env_options)

    def calibrate(self) -> int:
        """Batch-norm statistics for a random encoder, from frames of random episodes."""
        if self.config.perception.encoder.weights != "random" or self.config.calibration_frames <= 0:
            return 0
        frames, rng = [], np.random.default_rng(self.config.seed + 1)
        env = self.tracking_env()
        try:
            frame, _ = env.reset(seed=self.config.seed + 1)
            while len(frames) < self.config.calibration_frames:
                frames.append(frame)
                frame, _, terminated, truncated, _ = env.step(int(rng.integers(0, env.action_space.n)))
                if terminated or truncated:
                    frame, _ = env.reset()
        finally:
            env.close()
        self._calibrated = True
        return self.perception.calibrate(frames)

    def environment_spec(self) -> FeatureEnvSpec:
        """What each environment builds: the scenario, and this learner's encoder as it is now."""
        c = self.config
        state = {k: v.detach().cpu().clone() for k, v in self.perception.encoder.net.state_dict().items()}
        return FeatureEnvSpec(encoder=c.perception.encoder, encoder_state=state, scenario=c.scenario,
                              width=c.width, height=c.height, primitives=c.primitives, repeat=c.action_repeat,
                              own_process=c.environment_processes, env_options=c.env_options)

    def save(self) -> Path:
        c = self.config
        info = {"variant": c.variant, "scenario": c.scenario, "steps": self.progress.step,
                "stage_one_steps": c.stage_one_steps, "seconds": round(self.progress.seconds, 1),
                "episodes": len(self.progress.episode_scores), "seed": c.seed,
                "recent_AR": self.progress.recent_ar(), "action_repeat": c.action_repeat,
                "environments": c.environments}
        model = checkpoint.AgentModel(self.perception, self.learner.online, c.primitives, info,
                                      action_repeat=c.action_repeat)
        checkpoint.save(self.out / "agent.pt", model, compact=True)
        torch.save({"learner": self.learner.state_dict(),
                    "predictor": self.perception.predictor.model.state_dict(),
                    "predictor_optimiser": self.perception.predictor.optimiser.state_dict(),
                    "encoder_batchnorm": checkpoint.batchnorm_buffers(self.perception),
                    "progress": asdict(self.progress) | {"last_update": None},
                    "config": {"variant": c.variant, "scenario": c.scenario},
                    "rng": self.learner.rng.bit_generator.state}, self.out / "resume.pt")
        curve.write_run_curve(self.progress.episode_scores, self.out,
                              f"{c.variant} in {c.scenario}, seed {c.seed}")
        self._saved_at = self.progress.step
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
        self.perception.encoder.weights_changed()
        progress = state["progress"]
        self.progress = Progress(progress["step"], progress["episode"],
                                 curve.with_steps(progress["episode_scores"]), None, progress["seconds"],
                                 progress.get("decisions", 0))
        self.learner.rng.bit_generator.state = state["rng"]
        self._saved_at = self.progress.step
        self._calibrated = True

    # -- the loop ---------------------------------------------------------------------------

    def _focus(self, result: PerceptionResult) -> tuple[float, float]:
        """u_t; the image centre while perception has none yet (no intrinsic reward or penalty)."""
        c = self.config
        return result.attention.point if result.attention is not None else (c.width / 2, c.height / 2)

    def _perceive(self, stream: Stream, frame: dict[str, np.ndarray]) -> PerceptionResult:
        size = (self.config.width, self.config.height)
        finer = frame.get("attended")
        attended = None if finer is None else torch.from_numpy(finer)
        return stream.perception.step_features(torch.from_numpy(frame["features"]), size, attended=attended)

    def _begin(self, stream: Stream, frame: dict[str, np.ndarray]) -> None:
        stream.perception.reset()
        stream.policy.reset()
        stream.result = self._perceive(stream, frame)
        stream.episode = next(self._episode_ids)
        stream.tracking, stream.frames, stream.restarting = 0.0, 0, False

    def _decide(self, stream: Stream) -> int:
        """The stream's next action (ignored by an environment that is restarting)."""
        if stream.restarting or stream.result is None:
            return 0
        into_td = self.progress.step - self.config.stage_one_steps
        result = stream.result
        explore = epsilon(self.config.dqn, into_td)
        stream.action = stream.policy.act(result.features, result.alpha, explore=explore)
        stream.decided = result
        self.progress.decisions += 1
        return stream.action

    def _take(self, stream: Stream, observed: list[dict[str, np.ndarray]], frames: int, tracking: np.ndarray,
              terminated: bool, truncated: bool, on_step: OnStep | None) -> int:
        """What one environment's step brought (`observed`: its frames, `frames_of`): perceive
        each frame, store the decision with its summed reward; returns the frames it ran."""
        if stream.restarting:  # this step was the reset
            self._begin(stream, observed[0])
            return 0
        c, total = self.config, 0.0
        # The run ends at exactly `steps` frames: another environment's may be the last ones.
        frames = min(frames, c.steps - self.progress.step)
        if frames == 0:
            return 0
        for index in range(frames):
            result = self._perceive(stream, observed[index])
            frame_tracking = float(tracking[index])
            r = reward(c.variant, self._focus(result), c.width, c.height, tracking_reward=frame_tracking)
            total += r
            self.progress.step += 1
            if on_step is not None:
                focus_x, focus_y = self._focus(result)
                on_step(self.progress, {
                    "reward": r, "tracking": frame_tracking, "focus_x": focus_x, "focus_y": focus_y,
                    "epsilon": epsilon(c.dqn, self.progress.step - c.stage_one_steps),
                    "error": result.error or 0.0})
        stream.result = result
        stream.tracking += float(tracking[:frames].sum())
        stream.frames += frames
        decided = stream.decided
        assert decided is not None
        replay = self.learner.replay
        ring, episode = stream.index, stream.episode
        replay.add(decided.features, decided.alpha, stream.action, total, terminated, episode, ring)
        if terminated or truncated:
            replay.add(result.features, result.alpha, NO_ACTION, 0.0, False, episode, ring)
            self.progress.episode_scores.append((stream.tracking, stream.frames, self.progress.step))
            self.progress.episode += 1
            stream.restarting = True
        return frames

    def _learn(self) -> None:
        """The TD updates due (one per `update_every` frames of the TD stage)."""
        c = self.config
        while self._frames_to_update >= c.update_every:
            self._frames_to_update -= c.update_every
            if self.learner.ready():
                self.progress.last_update = self.learner.update()

    def _groups(self) -> list[list[Stream]]:
        """The streams of each environment group, in order (group g holds its environments'
        streams; `self.envs[g]` steps them)."""
        bounds = np.linspace(0, len(self.streams), self.config.groups + 1).round().astype(int)
        return [self.streams[a:b] for a, b in itertools.pairwise(bounds)]

    def run(self, on_step: OnStep | None = None) -> Path:
        c = self.config
        if not self._calibrated:
            self.calibrate()
        groups = self._groups()
        if not self.envs:
            self.envs = [feature_envs(self.environment_spec(), len(streams), c.environment_processes)
                         for streams in groups]
        first_seed = c.seed + 1000 * (self.progress.episode + 1)
        for envs, streams in zip(self.envs, groups, strict=True):
            observations, _ = envs.reset(seed=[first_seed + stream.index for stream in streams])
            for position, stream in enumerate(streams):
                self._begin(stream, frames_of(observations, position)[0])
        started = time.monotonic() - self.progress.seconds
        for group in range(len(groups)):
            self._send(group, groups[group])
        # Each group in turn: its step is waited for, perceived and decided on, and sent off
        # again at once, so it renders and encodes while the learner takes the other groups'.
        while self.progress.step < c.steps:
            for group, streams in enumerate(groups):
                self._learn()  # while the environments render and encode
                self._take_step(group, streams, on_step)
                if self.progress.step >= c.steps:
                    break
                self._send(group, streams)
            self.progress.seconds = time.monotonic() - started
            if self.progress.step - self._saved_at >= c.checkpoint_every:
                self.save()
        self._settle()
        return self.save()

    def _send(self, group: int, streams: list[Stream]) -> None:
        """The group's next actions, decided now, to its environments (which start stepping)."""
        self.envs[group].step_async(np.array([self._decide(stream) for stream in streams]))
        self._in_flight.add(group)

    def _take_step(self, group: int, streams: list[Stream], on_step: OnStep | None) -> None:
        """One group's step, as its environments return it: every stream's frames perceived,
        its decision stored, the TD updates it makes due counted."""
        c = self.config
        observations, _, terminated, truncated, info = self.envs[group].step_wait()
        self._in_flight.discard(group)
        for position, stream in enumerate(streams):
            ended = bool(terminated[position]), bool(truncated[position])
            ran = self._take(stream, frames_of(observations, position), int(info["frames"][position]),
                             info["rewards"][position], *ended, on_step)
            if self.progress.step > c.stage_one_steps:
                self._frames_to_update += min(ran, self.progress.step - c.stage_one_steps)

    def _settle(self) -> None:
        """The run has its frames: the steps still in flight are waited for and dropped, so the
        environments can be reset by a later `run` (their frames are past the run's end)."""
        for group in sorted(self._in_flight):
            self.envs[group].step_wait()
        self._in_flight.clear()

    def close(self) -> None:
        # The environment processes hold nothing worth waiting for (an interrupted run's state
        # is in the learner): they are ended, not asked to finish a step.
        for envs in self.envs:
            if isinstance(envs, gym.vector.AsyncVectorEnv):
                envs.close(terminate=True)
            else:
                envs.close()
        self.envs, self._in_flight = [], set()
