"""The training environments as the learner sees them: the twin's tracking environment with the
frozen encoder in front of it and each decision's primitive held for `repeat` frames, stepped
together through gymnasium's vector environments.

Why this shape. In lock-step training the render (pybullet's CPU renderer, holding the GIL) and
the encoder were more than half of a step, and the learner waited for both. Here each
environment renders and encodes in a process of its own (`AsyncVectorEnv`, spawned: never
forked, see the networking rules), and hands over 320 x 7 x 7 features instead of images, so
the learner's work (the predictor, the Q-network, the TD updates) overlaps theirs. The encoder is
frozen, so running it beside the environment changes nothing it computes: its weights are the
learner's own, passed in (`encoder_state`), so a random encoder's recalibrated statistics are
the same network in both places (tested).

An observation is a dict: the features of every frame the step ran ("features", `repeat` x 320 x
7 x 7), and, for an encoder that attends a finer stage, that stage's maps too ("attended",
`repeat` x 112 x 14 x 14): perception learns from every frame even when the policy decides every
`repeat` frames. `info` carries each
frame's tracking reward (`rewards`), how many frames ran (`frames`: fewer when the episode ended
inside a step, 1 after a reset) and the last frame's truth. Episodes restart at the next step
(gymnasium's next-step autoreset: the action sent then is ignored).
"""

from __future__ import annotations

import functools
import multiprocessing
import signal
from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from ease_agent.perception.encoder import (
    ATTENDED_SHAPES,
    EMBEDDED,
    FEATURE_SHAPE,
    EncoderConfig,
    FeatureEncoder,
)
from sim_twin.task.primitives import PrimitiveConfig

#: The per-step truth handed back (numbers only: the vector environment stacks them per key).
TRUTH_KEYS = ("tracking_reward", "distance", "bearing", "in_view")


@dataclass(frozen=True)
class FeatureEnvSpec:
    """Everything an environment process needs to build its environment and its encoder."""

    encoder: EncoderConfig
    encoder_state: dict[str, torch.Tensor]  # the learner's encoder weights and batch-norm statistics
    scenario: str = "room"
    width: int = 224
    height: int = 224
    primitives: PrimitiveConfig = field(default_factory=PrimitiveConfig)
    repeat: int = 1
    #: Built in a spawned process of its own: one thread for torch and the encoder (the learner
    #: and the other environments have the other cores), and Ctrl-C left to the learner, which
    #: saves the run and then ends the environments.
    own_process: bool = False
    env_options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.repeat < 1:
            raise ValueError(f"a primitive is held for at least one frame, not {self.repeat}")


class FeatureFrames(gym.Wrapper):
    """The tracking environment, observed through the frozen encoder, one decision per `repeat` frames."""

    def __init__(self, env: gym.Env, encoder: FeatureEncoder, repeat: int = 1) -> None:
        super().__init__(env)
        self.encoder, self.repeat = encoder, repeat
        shapes = {"features": FEATURE_SHAPE}
        if encoder.attends_finer_stage:
            shapes["attended"] = ATTENDED_SHAPES[encoder.config.attended]
        self.observation_space = gym.spaces.Dict({
            key: gym.spaces.Box(-np.inf, np.inf, (repeat, *size), np.float32)
            for key, size in shapes.items()})

    def _empty(self) -> dict[str, np.ndarray]:
        return {key: np.zeros(space.shape, np.float32) for key, space in self.observation_space.items()}

    def _encode_into(self, observation: dict[str, np.ndarray], index: int, frame: np.ndarray) -> None:
        features, attended = self.encoder.encode_stages(frame)
        observation["features"][index] = features[0].numpy()
        if attended is not None:
            observation["attended"][index] = attended[0].numpy()

    @staticmethod
    def _truth(info: dict[str, Any], rewards: np.ndarray, frames: int) -> dict[str, Any]:
        return {key: info[key] for key in TRUTH_KEYS} | {"rewards": rewards, "frames": frames}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):  # type: ignore[override]
        frame, info = self.env.reset(seed=seed, options=options)
        observation = self._empty()
        self._encode_into(observation, 0, frame)
        return observation, self._truth(info, np.zeros(self.repeat, np.float32), 1)

    def step(self, action: int):  # type: ignore[override]
        observation = self._empty()
        rewards = np.zeros(self.repeat, np.float32)
        terminated = truncated = False
        info: dict[str, Any] = {}
        frames = 0
        while frames < self.repeat and not (terminated or truncated):
            frame, reward, terminated, truncated, info = self.env.step(action)
            self._encode_into(observation, frames, frame)
            rewards[frames] = reward
            frames += 1
        return observation, float(rewards.sum()), terminated, truncated, self._truth(info, rewards, frames)


def frames_of(observations: dict[str, np.ndarray], env: int) -> list[dict[str, np.ndarray]]:
    """One environment's part of a vector step's observation, frame by frame: each frame's
    {"features"} (and {"attended"}), in the order they ran."""
    mine = {key: value[env] for key, value in observations.items()}
    return [{key: value[index] for key, value in mine.items()} for index in range(len(mine["features"]))]


def make_feature_env(spec: FeatureEnvSpec) -> FeatureFrames:
    """Build one environment with its encoder (module level: a spawned process calls it)."""
    from sim_twin.env import EaseTrackEnv  # in the environment's process only

    threads = None
    if spec.own_process:
        threads = 1
        # A spawned environment leaves Ctrl-C to the learner. Only there: AsyncVectorEnv also
        # builds one environment in the learner's process (to read the spaces), which must keep
        # its Ctrl-C (ignored there, `ease train` could no longer be interrupted).
        if multiprocessing.parent_process() is not None:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
    encoder = FeatureEncoder(replace(spec.encoder, weights=EMBEDDED, threads=threads))
    encoder.net.load_state_dict(spec.encoder_state)
    encoder.weights_changed()
    env = EaseTrackEnv(spec.scenario, width=spec.width, height=spec.height,
                       primitives=spec.primitives.primitives(), **spec.env_options)
    return FeatureFrames(env, encoder, spec.repeat)


class InTurnVectorEnv(gym.vector.SyncVectorEnv):
    """The environments in this process, one after the other, behind AsyncVectorEnv's two-call
    step, so the learner has one loop for both (here the step runs at `step_wait`)."""

    def step_async(self, actions: np.ndarray) -> None:
        self._waiting_actions = actions

    def step_wait(self):  # type: ignore[no-untyped-def]
        return self.step(self._waiting_actions)


def feature_envs(spec: FeatureEnvSpec, count: int,
                 processes: bool) -> gym.vector.AsyncVectorEnv | InTurnVectorEnv:
    """`count` environments: each in a spawned process of its own, or all in this one (`processes`
    False: for tests and for a machine with one core)."""
    if count < 1:
        raise ValueError(f"training needs at least one environment, not {count}")
    makers = [functools.partial(make_feature_env, spec) for _ in range(count)]
    autoreset = gym.vector.AutoresetMode.NEXT_STEP
    if processes:
        return gym.vector.AsyncVectorEnv(makers, context="spawn", autoreset_mode=autoreset)
    return InTurnVectorEnv(makers, autoreset_mode=autoreset)
