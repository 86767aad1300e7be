"""The DQN learns in the twin: a person who always stands 25 degrees to the robot's left. After
short, seeded training runs the greedy policy ends its episodes facing the person more squarely
than the do-nothing policy (stop) and a random one do, and turns left (turn left, forward-left)
far more often than a random policy does.

Why these numbers hold on any CPU. A short run's outcome is chaotic in the float results: with
the paper's one-step TD target, 500 steps learnt the turn in about half of the training seeds,
and which half changed with torch's kernels (AVX-512 here, AVX2, default): seed 0 failed on an
AVX-512 machine and passed on an AMD one. The random encoder's features barely tell one view
of the standing person from the next, so the learner is in effect choosing the best of seven
constant actions from about 60 samples each, and a turn gains only a degree (0.022 reward) a
step. So the task is made easy to learn, and the seeds are asked together:
- an 8-step return (`n_step`; a turn's gain summed over eight steps, not one), an update every
  step and exploration that never drops below 0.2. Measured over training seeds 0-2 under the
  native (AVX-512) kernels and 0-3 under AVX2 and default, 11 runs: every one ended its episodes
  3-15 degrees off the person, where stop ends at 24.8 and random at 22. With a 4-step return 1 run in 4 still
  stayed at 19-37 degrees; with the one-step target, 5 of 12;
- three training seeds, judged by their medians: the median final bearing must be below 0.7 of
  stop's and below random's, the median leftward share twice random's. One seed may fail
  however badly (ending even turned the wrong way), and a learner that learns nothing stays at
  19-28 degrees and fails.
`make test` runs it again under ATEN_CPU_CAPABILITY=default (the `learning` marker).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from ease_agent.control.dqn import DqnConfig
from ease_agent.perception.encoder import EncoderConfig
from ease_agent.perception.pipeline import PerceptionConfig, PerceptionResult
from ease_agent.training.trainer import TrainConfig, Trainer
from sim_twin.task.primitives import INDEX

# Learns, trains or compares learned behaviour: the suite runs it again under other CPU kernels.
pytestmark = pytest.mark.learning

LEFTWARDS = {INDEX["turn_left"], INDEX["forward_left"]}
EPISODE = 40
TRAINING_SEEDS = (0, 1, 2)
EVALUATION_EPISODES = (97, 98, 99)


def small_task(out: Path, seed: int = 0) -> Trainer:
    config = TrainConfig(
        variant="supervised", steps=500, stage_one_steps=100, update_every=1, checkpoint_every=10**9,
        # A decision every frame (the default decides every 4th): the task and its figures were
        # measured so, and 500 frames hold a quarter of the decisions otherwise.
        calibration_frames=32, seed=seed, environments=1, environment_processes=False, action_repeat=1,
        # ONNX Runtime runs the frozen encoder, as `ease train` does: 1.8x torch's pass.
        perception=PerceptionConfig(encoder=EncoderConfig(backend="onnxruntime")),
        dqn=DqnConfig(hidden=64, replay_capacity=5000, batch=16, learning_rate=1e-3, gamma=0.9, burn_in=2,
                      unroll=8, n_step=8, target_sync_every=25, epsilon_decay_steps=250, epsilon_end=0.2,
                      seed=seed),
        env_options={"max_steps": EPISODE, "target_bearing": math.radians(25),
                     "target_actions": ("stop", "wave")})
    return Trainer(config, out)


Choose = Callable[[PerceptionResult, object], int]


def play(trainer: Trainer, choose: Choose, seed: int) -> tuple[float, float]:
    """One episode, perceived by the trainer's perception (still learning, as in training);
    (share of leftward actions, |bearing| at the end in degrees)."""
    env = trainer.tracking_env()
    try:
        frame, _ = env.reset(seed=seed)
        trainer.perception.reset()
        trainer.policy.reset()
        result = trainer.perception.step(frame)
        leftwards, info = 0, {}
        for _ in range(EPISODE):
            action = choose(result, result.alpha)
            leftwards += action in LEFTWARDS
            frame, _, _, _, info = env.step(action)
            result = trainer.perception.step(frame)
    finally:
        env.close()
    return leftwards / EPISODE, abs(math.degrees(info["bearing"]))


def evaluate(trainer: Trainer, choose: Choose) -> tuple[float, float]:
    """Mean (leftward share, final |bearing|) over the evaluation episodes."""
    scores = np.array([play(trainer, choose, seed) for seed in EVALUATION_EPISODES])
    return float(scores[:, 0].mean()), float(scores[:, 1].mean())


@pytest.mark.timeout(900)
def test_the_learned_policy_turns_towards_a_target_on_its_left(tmp_path: Path) -> None:
    learned: list[tuple[float, float]] = []
    rng = np.random.default_rng(7)
    for seed in TRAINING_SEEDS:
        trainer = small_task(tmp_path / f"seed{seed}", seed)
        try:
            trainer.run()
            assert trainer.learner.updates > 100
            if not learned:  # the baselines, in the same episodes
                random_share, random_bearing = evaluate(trainer, lambda r, a: int(rng.integers(0, 7)))
                _, stop_bearing = evaluate(trainer, lambda r, a: INDEX["stop"])
            greedy = trainer.policy.act
            learned.append(evaluate(trainer, lambda r, a: greedy(r.features, a)))  # noqa: B023
        finally:
            trainer.close()
    shares, bearings = np.array(learned).T
    report = {"learned": learned, "random": (random_share, random_bearing), "stop": stop_bearing}
    print(report)  # shown with -s, and beside a failure
    assert stop_bearing > 20.0, report  # the person stays on the left unless the robot turns
    # Medians: one seed that fails (ends anywhere, even turned the wrong way) cannot decide it.
    assert np.median(bearings) < 0.7 * stop_bearing and np.median(bearings) < random_bearing, report
    assert np.median(shares) >= 2 * random_share, report
