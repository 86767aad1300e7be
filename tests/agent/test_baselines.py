"""The baselines that need no learned model, run in the twin: the PID oracle, MIL+PID and HOG+PID
turn towards a person on either side; the random policy scores below the oracle; `stop` never
moves; HOG+PID reads no ground truth and its detector finds the person in a rendered frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ease_agent.control.steering import Pid, PidGains, bearing_of, nearest_primitive
from ease_agent.evaluation.baselines import STOP, OraclePid, RandomPolicy, StopPolicy, TrackerPid
from ease_agent.evaluation.detector_pid import HogPid, first_choice, nearest
from ease_agent.evaluation.episodes import run_episodes
from ease_agent.evaluation.hog import Detection
from ease_agent.evaluation.policies import BASELINES, POLICIES, make_policy
from sim_twin.env import EaseTrackEnv
from sim_twin.task.primitives import INDEX, PRIMITIVES
from sim_twin.world import TwinWorld, WorldConfig


def test_nearest_primitive_and_pid() -> None:
    assert nearest_primitive(0.0, 0.0) == INDEX["stop"]
    assert nearest_primitive(0.5, 0.0) == INDEX["forward"]
    assert nearest_primitive(0.0, 2.0) == INDEX["turn_left"]
    assert nearest_primitive(0.0, -2.0) == INDEX["turn_right"]
    assert nearest_primitive(0.15, 0.26) == INDEX["forward_left"]
    pid = Pid(PidGains(kp=2.0, ki=1.0, kd=0.5), dt=0.1)
    assert pid(1.0) == pytest.approx(2.0 + 0.1)  # no derivative on the first error
    assert pid(0.0) == pytest.approx(0.0 + 0.1 + 0.5 * (0.0 - 1.0) / 0.1)


@pytest.mark.parametrize("policy", [OraclePid, TrackerPid, HogPid])
@pytest.mark.parametrize("side", [1, -1])
def test_the_baseline_turns_towards_a_person_on_either_side(policy: type, side: int) -> None:
    env = EaseTrackEnv("room", max_steps=60, target_bearing=side * math.radians(25), target_actions=("stop",))
    try:
        frame, info = env.reset(seed=3)
        start = info["bearing"]
        chooser = policy()
        chooser.begin(frame, info)
        turned = []
        for _ in range(60):
            action = chooser.act(frame, info)
            turned.append(action)
            frame, _, _, _, info = env.step(action)
    finally:
        env.close()
    towards = ("turn_left", "forward_left") if side > 0 else ("turn_right", "forward_right")
    assert sum(a in {INDEX[n] for n in towards} for a in turned) >= 10
    assert abs(info["bearing"]) < abs(start) / 2, (start, info["bearing"])


def test_mil_needs_the_person_in_the_first_frame() -> None:
    with pytest.raises(ValueError, match="first frame"):
        TrackerPid().begin(np.zeros((224, 224, 3), np.uint8), {"box": None, "distance": 2.5})


def test_the_oracle_outscores_the_random_policy_in_the_same_episodes() -> None:
    options = {"max_steps": 150, "target_actions": ("walk",)}
    oracle = run_episodes(OraclePid(), "room", [11, 12], **options)
    chance = run_episodes(RandomPolicy(0), "room", [11, 12], **options)
    assert [t.seed for t in oracle] == [t.seed for t in chance]
    assert sum(t.score.reward for t in oracle) > sum(t.score.reward for t in chance) + 20
    assert all(t.errors is None and t.frames == t.score.length + 1 for t in oracle)


def test_every_baseline_is_registered() -> None:
    assert {"stop", "hog_pid", "mil_pid", "random", "oracle_pid"} <= set(BASELINES)
    assert isinstance(make_policy("stop", 0), StopPolicy) and isinstance(make_policy("hog_pid", 0), HogPid)


def test_the_default_table_has_the_focus_steered_agent_the_command_line_ships() -> None:
    """`ease eval`'s default policies include the steering `ease agent` and `ease sim` default to,
    built on the shipped `ease` checkpoint with the focus PID."""
    from ease_cli.options import DEFAULT_STEERING

    assert DEFAULT_STEERING == "focus" and "ease_focus_pid" in POLICIES
    policy = make_policy("ease_focus_pid", 0)
    assert policy.controller.config.steer == "focus"


def test_stop_never_moves_the_robot() -> None:
    trace = run_episodes(StopPolicy(), "room", [3], max_steps=30)[0]
    assert trace.actions == [STOP] * 30 and PRIMITIVES[STOP].linear == PRIMITIVES[STOP].angular == 0.0
    # The base settles on the floor by a few millimetres; it does not drive or turn.
    poses = np.array(trace.robot)
    assert np.abs(poses - poses[0]).max() < 0.01, np.abs(poses - poses[0]).max(axis=0)


class _Untouchable(dict):  # type: ignore[type-arg]
    """The twin's truth, locked: reading any of it fails the test."""

    def __getitem__(self, key: object) -> object:
        raise AssertionError(f"HOG+PID read the ground truth {key!r}")

    def get(self, key: object, default: object = None) -> object:
        raise AssertionError(f"HOG+PID read the ground truth {key!r}")


def test_hog_pid_drives_from_the_camera_alone() -> None:
    env = EaseTrackEnv("room", max_steps=30)
    policy = HogPid()
    try:
        frame, _ = env.reset(seed=4)
        policy.begin(frame, _Untouchable())
        actions = []
        for _ in range(30):
            actions.append(policy.act(frame, _Untouchable()))
            frame, *_ = env.step(actions[-1])
    finally:
        env.close()
    assert all(a in range(len(PRIMITIVES)) for a in actions)
    assert policy.frames_without < 30  # it saw the person, so it steered on something


def _fully_in_view(world: TwinWorld, frames: int = 30) -> tuple[np.ndarray, tuple[float, ...]]:
    """The first frame (of the default world, standing still) whose person box lies inside the image."""
    for _ in range(frames):
        truth = world.truth()
        if truth.box is not None and truth.box[0] > 0 and truth.box[2] < world.config.width:
            return world.render(), truth.box
        world.step(1 / 30)
    raise AssertionError("the default room's person never stood wholly in view in the first second")


def test_hog_finds_the_person_standing_in_front() -> None:
    # Plain clothes: the detector's settings were measured on them (a patterned shirt can hide
    # this seed's person from HOG; the evaluation measures HOG+PID with patterns).
    world = TwinWorld(WorldConfig(patterned_clothes=False))
    try:
        frame, box = _fully_in_view(world)
        truth = world.truth()
    finally:
        world.close()
    policy = HogPid()
    found = policy.detector.detect(frame)
    assert found, "no person detected at 224 px (1.5x upscaled inside the detector)"
    chosen = first_choice(found, frame.shape[1])
    x0, y0, x1, y1 = box
    # The detection window (with its margins) holds the person's box centre, and its centre
    # column lies on the person.
    assert chosen.box[0] <= (x0 + x1) / 2 <= chosen.box[2] and chosen.box[1] <= (y0 + y1) / 2 <= chosen.box[3]
    assert x0 <= chosen.centre_x <= x1
    assert 0.8 <= chosen.height / (y1 - y0) <= 1.5
    bearing, distance = policy.estimate(chosen, frame.shape[1])
    assert abs(bearing - truth.bearing) < math.radians(5)
    assert abs(distance - truth.distance) < 0.35 * truth.distance


def test_the_detection_it_follows() -> None:
    def at(x: float, height: float = 100.0) -> Detection:
        return Detection((x - 20, 50, x + 20, 50 + height), 1.0, 1)

    # First the largest, a central one preferred; then whoever is nearest the last choice.
    assert first_choice([at(20, 120), at(112, 110)], 224).centre_x == 112
    assert first_choice([at(100, 60), at(150, 130)], 224).centre_x == 150
    assert nearest([at(30), at(160)], last=at(140)).centre_x == 160
    assert bearing_of(112, 224) == 0.0 and bearing_of(0, 224) == pytest.approx(math.radians(34.5))
