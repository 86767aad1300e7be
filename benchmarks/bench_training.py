"""Training throughput in the twin: camera frames per second with learning, for the trainer as
`ease train` runs it (a decision every 4th frame and an update every 4 decisions; two
environments, each rendering and encoding in a spawned process of its own, overlapping the
learner) against the issue's 30 frames/s; against the trainer deciding every frame with an
update every 4 frames (its default before, "today's trainer" of the agent issue); against the
same trainer in lock-step (one environment in the learner's process: its shape before that);
against the two environments stepping together rather than in turn
(`TrainConfig.environment_groups` 1); and against the bare environment (physics + render a
frame, random actions, no perception or learning), all measured in the same run. Beside them:
deciding every 4th frame but updating every 4th frame, and the paper's 1024-unit LSTM-QVal, to
show what each costs. The encoder is Lite0 (ImageNet) in ONNX Runtime with the predictor on its
stride-16 stage, `ease train`'s default.

    .venv/bin/python benchmarks/bench_training.py [--quick] [--steps 400]

Writes benchmarks/results/training.json (not with --quick).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from common import figure, finish

from ease_agent.control.dqn import DqnConfig
from ease_agent.perception.encoder import EncoderConfig
from ease_agent.perception.pipeline import PerceptionConfig
from ease_agent.training.trainer import Progress, TrainConfig, Trainer
from sim_twin.registration import register_environments

TARGET_STEPS_PER_S = 30.0
LITE0 = EncoderConfig(weights="imagenet", architecture="efficientnet_lite0", backend="onnxruntime",
                      attended="stride16")
#: The DQN the rates are taken with (LSTM-QVal 256; the paper's 1024 is measured beside it).
DQN = DqnConfig(hidden=256, batch=32, learning_rate=1e-4, gamma=0.99, target_sync_every=500,
                replay_capacity=5_000, epsilon_decay_steps=1_000)
#: The trainer's decision period before (a decision every frame, an update every 4), the baseline.
EVERY_FRAME = {"action_repeat": 1, "update_every": 4}


def environment_rate(steps: int) -> float:
    register_environments()
    env = gym.make("sim_twin.registration:EaseTrack-Room-v0").unwrapped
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


@dataclass(frozen=True)
class Rates:
    stage_one: float  # frames/s, predictor only
    learning: float  # frames/s with TD updates
    decisions: float  # decisions/s with TD updates
    updates: int


def training_rates(stage_one: int, learning: int, **changes: Any) -> Rates:
    """Frames per second in stage one (predictor only) and with the TD loss, after the start-up
    (processes spawned, ONNX sessions built: the first frame is not timed)."""
    marks: dict[str, tuple[float, int]] = {}

    def on_step(progress: Progress, _: dict[str, float]) -> None:
        if progress.step == 1:
            marks["start"] = (time.perf_counter(), progress.decisions)
        elif progress.step == stage_one:
            marks["stage_two"] = (time.perf_counter(), progress.decisions)
        elif progress.step == stage_one + learning:  # before the final checkpoint and its curve
            marks["end"] = (time.perf_counter(), progress.decisions)

    config = TrainConfig(variant="ease", steps=stage_one + learning, stage_one_steps=stage_one,
                         checkpoint_every=10**9, dqn=DQN, perception=PerceptionConfig.for_encoder(LITE0))
    config = replace(config, **changes)
    with tempfile.TemporaryDirectory() as folder:
        trainer = Trainer(config, Path(folder))
        try:
            trainer.run(on_step)
            updates = trainer.learner.updates
        finally:
            trainer.close()
    (started, _), (second, decided), (ended, decisions) = marks["start"], marks["stage_two"], marks["end"]
    return Rates((stage_one - 1) / (second - started), learning / (ended - second),
                 (decisions - decided) / (ended - second), updates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--steps", type=int, default=400, help="frames with learning (after 100 without)")
    args = parser.parse_args()
    torch.set_num_threads(1)  # the learner's core; the environments have their own
    learning = 60 if args.quick else args.steps
    stage_one = 30 if args.quick else 100
    bare = environment_rate(learning)
    shipped = training_rates(stage_one, learning)
    every_frame = training_rates(stage_one, learning, **EVERY_FRAME)
    lock_step = training_rates(stage_one, learning, environments=1, environment_processes=False)
    record = {
        "training": figure(shipped.learning, TARGET_STEPS_PER_S,
                           "frames/s with learning, 2 environment processes (baseline: the 30/s target)",
                           1.0, higher_is_better=True, updates=shipped.updates, stage_one=shipped.stage_one,
                           decisions_per_s=shipped.decisions),
        "training_vs_every_frame": figure(
            shipped.learning, every_frame.learning, "frames/s with learning, a decision every 4th frame "
            "and an update every 16th (baseline: a decision every frame, an update every 4th: the "
            "default before)", 1.0, higher_is_better=True, decisions_per_s=shipped.decisions,
            every_frame_decisions_per_s=every_frame.decisions, every_frame_stage_one=every_frame.stage_one),
        "training_vs_lock_step": figure(
            shipped.learning, lock_step.learning,
            "frames/s with learning, 2 environment processes (baseline: 1 in the learner's process)",
            1.0, higher_is_better=True, lock_step_stage_one=lock_step.stage_one),
    }
    if not args.quick:  # a quick run (the suite's smoke test) has the headline figures only
        together = training_rates(stage_one, learning, environment_groups=1)
        record["training_vs_stepped_together"] = figure(
            shipped.learning, together.learning,
            "frames/s with learning, the 2 environments stepping in turn (baseline: both stepping together "
            "and waiting while the learner perceives both, the trainer before)", 1.0, higher_is_better=True,
            stage_one=shipped.stage_one, together_stage_one=together.stage_one)
        frequent = training_rates(stage_one, learning, update_every=4)
        paper = training_rates(stage_one, learning, dqn=replace(DQN, hidden=1024))
        record |= variants(shipped, frequent, paper)
    record["training_vs_environment"] = figure(
        shipped.learning, bare, "frames/s with learning (baseline: the bare environment in one process)",
        None, higher_is_better=True)
    defaults = TrainConfig()
    record["settings"] = {"dqn": asdict(DQN), "action_repeat": defaults.action_repeat,
                          "update_every_frames": defaults.update_every, "encoder": asdict(LITE0),
                          "learner_torch_threads": 1}
    finish("training", record, quick=args.quick, torch=torch.__version__)


def variants(shipped: Rates, frequent: Rates, paper: Rates) -> dict[str, Any]:
    """What more frequent updates and the paper's LSTM size cost, against `ease train`'s default."""
    return {
        "training_update_every_4": figure(
            frequent.learning, shipped.learning, "frames/s with learning, deciding every 4th frame and "
            "updating every 4th (baseline: an update every 16th, the default)", None,
            higher_is_better=True, decisions_per_s=frequent.decisions, updates=frequent.updates),
        "training_paper_sized_q_network": figure(
            paper.learning, shipped.learning, "frames/s with learning, LSTM-QVal 1024 (baseline: 256)", None,
            higher_is_better=True),
    }


if __name__ == "__main__":
    main()
