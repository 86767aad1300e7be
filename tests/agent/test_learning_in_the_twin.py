"""The DQN learns in the twin: a person who always stands to the robot's left. After a short,
seeded training run the greedy policy turns left (turn left, forward-left) far more often than a
random policy does, and ends the episode facing the person more squarely."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ease_agent.control.dqn import DqnConfig
from ease_agent.control.primitives import INDEX
from ease_agent.training.trainer import TrainConfig, Trainer

LEFTWARDS = {INDEX["turn_left"], INDEX["forward_left"]}
EPISODE = 40


def small_task(out: Path) -> Trainer:
    config = TrainConfig(
        variant="supervised", steps=500, stage_one_steps=100, update_every=2, checkpoint_every=10**9,
        calibration_frames=32, seed=0,
        dqn=DqnConfig(hidden=64, replay_capacity=5000, batch=16, learning_rate=1e-3, gamma=0.9, burn_in=2,
                      unroll=4, target_sync_every=25, epsilon_decay_steps=250, seed=0),
        env_options={"max_steps": EPISODE, "target_bearing": math.radians(25),
                     "target_actions": ("stop", "wave")})
    return Trainer(config, out)


def play(trainer: Trainer, choose, seed: int) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """One episode; (share of leftward actions, |bearing| at the end in degrees)."""
    result, alpha = trainer._start_episode(seed)
    leftwards, info = 0, {}
    for _ in range(EPISODE):
        action = choose(result, alpha)
        leftwards += action in LEFTWARDS
        frame, _, _, _, info = trainer.env.step(action)
        result, alpha = trainer._observe(frame)
    return leftwards / EPISODE, abs(math.degrees(info["bearing"]))


@pytest.mark.timeout(600)
def test_the_learned_policy_turns_towards_a_target_on_its_left(tmp_path: Path) -> None:
    trainer = small_task(tmp_path)
    try:
        trainer.run()
        assert trainer.learner.updates > 100
        rng = np.random.default_rng(7)
        random_share, random_bearing = play(trainer, lambda r, a: int(rng.integers(0, 7)), seed=99)
        greedy = trainer.policy.act
        learned_share, learned_bearing = play(trainer, lambda r, a: greedy(r.features, a), seed=99)
    finally:
        trainer.close()
    assert learned_share >= 0.6, (learned_share, random_share)
    assert learned_share >= 2 * random_share
    assert learned_bearing < random_bearing and learned_bearing < 20.0
