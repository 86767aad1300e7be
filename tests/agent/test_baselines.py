"""The baselines that need no learned model, run in the twin: the PID oracle and MIL+PID turn
towards a person on either side; the random policy scores below both."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ease_agent.control.primitives import INDEX
from ease_agent.evaluation.baselines import (
    OraclePid,
    Pid,
    PidGains,
    RandomPolicy,
    TrackerPid,
    nearest_primitive,
)
from ease_agent.evaluation.episodes import run_episodes
from sim_twin.env import EaseTrackEnv


def test_nearest_primitive_and_pid() -> None:
    assert nearest_primitive(0.0, 0.0) == INDEX["stop"]
    assert nearest_primitive(0.5, 0.0) == INDEX["forward"]
    assert nearest_primitive(0.0, 2.0) == INDEX["turn_left"]
    assert nearest_primitive(0.0, -2.0) == INDEX["turn_right"]
    assert nearest_primitive(0.15, 0.26) == INDEX["forward_left"]
    pid = Pid(PidGains(kp=2.0, ki=1.0, kd=0.5), dt=0.1)
    assert pid(1.0) == pytest.approx(2.0 + 0.1)  # no derivative on the first error
    assert pid(0.0) == pytest.approx(0.0 + 0.1 + 0.5 * (0.0 - 1.0) / 0.1)


@pytest.mark.parametrize("policy", [OraclePid, TrackerPid])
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
