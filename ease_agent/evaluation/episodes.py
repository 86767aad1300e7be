"""Running a policy through AD-VAT episodes in the twin, lock-step, and keeping what the metrics
need. The same seed gives every policy the same room and the same person.

Frame k of an episode is the k-th observation: frame 0 comes from `reset`, frame k + 1 from the
k-th step. A policy sees frame k and the twin's ground truth for it (only the oracle and the
tracker's first frame may use the truth) and chooses the action that produces frame k + 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ease_agent.control.controller import EaseController
from ease_agent.perception.summary import KeyframeSummary
from sim_twin.env import EaseTrackEnv
from sim_twin.scenarios import Scenario
from sim_twin.task.tracking import EpisodeScore, in_view_share


class Policy(Protocol):
    name: str
    #: False for a policy that never looks at the camera (it acts on the truth, or on nothing):
    #: its episodes run without rendering, two thirds of an episode's time, and score the same.
    needs_frames: bool

    def begin(self, frame: np.ndarray, info: dict[str, Any]) -> None:
        """A new episode starts with this frame."""

    def act(self, frame: np.ndarray, info: dict[str, Any]) -> int:
        """The primitive's index for this frame."""


class ControllerPolicy:
    """A learned checkpoint through the same controller as the live agent. It keeps perception's
    segmentation signal: L_E of every frame and the frames chosen as keyframes."""

    needs_frames = True

    def __init__(self, name: str, controller: EaseController) -> None:
        self.name, self.controller = name, controller
        self.errors: list[float | None] = []
        self.keyframes: list[int] = []
        self.keyframe_jpegs: list[bytes] = []
        self.pan: float | None = None  # the head's pan the last decision asked for (None: no head)

    def begin(self, frame: np.ndarray, info: dict[str, Any]) -> None:
        self.controller.reset()
        self.errors, self.keyframes, self.keyframe_jpegs = [], [], []
        self.pan = None

    @property
    def needs_depth(self) -> bool:
        """Whether the controller judges its focus by depth (`ControllerConfig.depth`): then the
        episodes render the camera's depth beside its colour."""
        return self.controller.config.depth is not None

    def act(self, frame: np.ndarray, info: dict[str, Any]) -> int:
        decision = self.controller.decide(frame, bumper=bool(info.get("bumper")), depth=info.get("depth"))
        self.errors.append(decision.perception.error)
        self._keep(decision.perception.keyframe)
        self.pan = decision.pan
        return decision.action

    def end(self, frame: np.ndarray, info: dict[str, Any]) -> None:
        """The episode's last frame: its L_E, and the keyframe of the segment it closes."""
        self.act(frame, info)
        self._keep(self.controller.perception.finish())

    def _keep(self, keyframe: KeyframeSummary | None) -> None:
        if keyframe is not None:
            self.keyframes.append(keyframe.frame)
            self.keyframe_jpegs.append(keyframe.jpeg)


@dataclass(frozen=True)
class EpisodeTrace:
    """One episode, as plain data (it crosses process boundaries)."""

    policy: str
    scenario: str
    seed: int
    score: EpisodeScore
    rewards: list[float]  # per step
    actions: list[int]  # per step
    in_view: list[bool]  # per frame
    true_actions: list[int]  # the person's action index per frame
    robot: list[tuple[float, float, float]]  # x, y, yaw per frame
    target: list[tuple[float, float, float]]  # x, y, yaw per frame
    errors: list[float | None] | None = None  # L_E per frame, where the policy has one
    keyframes: list[int] | None = None
    keyframe_jpegs: list[bytes] | None = None
    seconds: float | None = None  # how long it took to run, where that was measured

    @property
    def frames(self) -> int:
        return len(self.true_actions)

    @property
    def in_view_share(self) -> float:
        return in_view_share(self.in_view[1:])  # the frames the policy's actions produced

    def true_boundaries(self) -> list[int]:
        """Frames at which the person's action changes."""
        acts = self.true_actions
        return [k for k in range(1, len(acts)) if acts[k] != acts[k - 1]]


def run_episode(policy: Policy, env: EaseTrackEnv, seed: int) -> EpisodeTrace:
    frame, info = env.reset(seed=seed)
    policy.begin(frame, info)
    rewards: list[float] = []
    actions: list[int] = []
    infos = [_without_depth(info)]
    while True:
        action = policy.act(frame, info)
        if (pan := getattr(policy, "pan", None)) is not None:
            env.point_head(pan)
        frame, reward, terminated, truncated, info = env.step(action)
        rewards.append(float(reward))
        actions.append(int(action))
        infos.append(_without_depth(info))
        if terminated or truncated:
            break
    signals = policy if isinstance(policy, ControllerPolicy) else None
    if signals:
        signals.end(frame, info)  # every frame has its L_E, every segment its keyframe
    return EpisodeTrace(
        policy=policy.name, scenario=env.scenario, seed=seed,
        score=EpisodeScore(sum(rewards), len(rewards), bool(terminated)), rewards=rewards, actions=actions,
        in_view=[bool(i["in_view"]) for i in infos], true_actions=[int(i["action_index"]) for i in infos],
        robot=[tuple(map(float, i["robot"])) for i in infos],  # type: ignore[misc]
        target=[tuple(map(float, i["target"])) for i in infos],  # type: ignore[misc]
        errors=list(signals.errors) if signals else None,
        keyframes=list(signals.keyframes) if signals else None,
        keyframe_jpegs=list(signals.keyframe_jpegs) if signals else None)


def _without_depth(info: dict[str, Any]) -> dict[str, Any]:
    """A step's info as the trace keeps it: a depth image (200 kB a frame) is the policy's alone."""
    return {key: value for key, value in info.items() if key != "depth"} if "depth" in info else info


def run_episodes(policy: Policy, scenario: str | Scenario, seeds: Sequence[int],
                 **env_options: Any) -> list[EpisodeTrace]:
    env = EaseTrackEnv(scenario, observe=getattr(policy, "needs_frames", True),
                       depth=getattr(policy, "needs_depth", False), **env_options)
    try:
        return [run_episode(policy, env, seed) for seed in seeds]
    finally:
        env.close()
