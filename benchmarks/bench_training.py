"""Training throughput in the twin, lock-step: environment steps per second with learning (the
shipped checkpoints' settings: LSTM-QVal 64, batch 16, one update every 2 steps; the encoder in
ONNX Runtime, as `ease train` runs it, and in torch for comparison), against the
issue's 25 steps/s; and against the bare environment (physics + render for each step, random
actions, no perception or learning) measured in the same run, which bounds what training can do.

    .venv/bin/python benchmarks/bench_training.py [--quick] [--steps 400]

Writes benchmarks/results/training.json (not with --quick).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from common import figure, finish

from ease_agent.control.dqn import DqnConfig
from ease_agent.perception.encoder import EncoderConfig
from ease_agent.perception.pipeline import PerceptionConfig
from ease_agent.training.trainer import Progress, TrainConfig, Trainer
from sim_twin.registration import register_environments

TARGET_STEPS_PER_S = 25.0


def environment_rate(steps: int) -> float:
    register_environments()
    env = gym.make("EaseTrack-Room-v0").unwrapped
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    started = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(0, env.action_space.n)))
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - started)
    env.close()
    return rate


def training_rates(stage_one: int, learning: int, backend: str) -> tuple[float, float, int]:
    """Steps per second in stage one (predictor only) and with the TD loss, and the updates made."""
    marks: dict[str, float] = {}

    def on_step(progress: Progress, _: dict[str, float]) -> None:
        if progress.step == 1:
            marks["start"] = time.perf_counter()
        elif progress.step == stage_one:
            marks["stage_two"] = time.perf_counter()

    shipped = DqnConfig(hidden=64, batch=16, learning_rate=1e-3, gamma=0.9, target_sync_every=25,
                        epsilon_decay_steps=learning, replay_capacity=5_000)
    config = TrainConfig(variant="ease", steps=stage_one + learning, stage_one_steps=stage_one,
                         update_every=2, checkpoint_every=10**9, calibration_frames=16, dqn=shipped,
                         perception=PerceptionConfig(encoder=EncoderConfig(backend=backend)))
    with tempfile.TemporaryDirectory() as folder:
        trainer = Trainer(config, Path(folder))
        try:
            trainer.run(on_step)
            ended = time.perf_counter()
            updates = trainer.learner.updates
        finally:
            trainer.close()
    return ((stage_one - 1) / (marks["stage_two"] - marks["start"]), learning / (ended - marks["stage_two"]),
            updates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--steps", type=int, default=400, help="steps with learning (after 100 without)")
    args = parser.parse_args()
    learning = 60 if args.quick else args.steps
    stage_one = 30 if args.quick else 100
    bare = environment_rate(learning)
    predictor_only, with_learning, updates = training_rates(stage_one, learning, "onnxruntime")
    _, with_torch, _ = training_rates(stage_one, learning, "torch")
    record = {
        "training": figure(with_learning, TARGET_STEPS_PER_S,
                           "environment steps/s with learning (baseline: the 25 steps/s target)", 1.0,
                           higher_is_better=True, updates=updates, torch_threads=torch.get_num_threads(),
                           encoder_backend="onnxruntime (ease train's default)"),
        "training_onnxruntime_vs_torch": figure(
            with_learning, with_torch, "steps/s with learning, ONNX Runtime encoder (baseline: torch)",
            1.0, higher_is_better=True),
        "training_vs_environment": figure(
            with_learning, bare, "environment steps/s with learning (baseline: the bare environment)", None,
            higher_is_better=True, stage_one_steps_per_s=predictor_only),
    }
    finish("training", record, quick=args.quick, torch=torch.__version__)


if __name__ == "__main__":
    main()
