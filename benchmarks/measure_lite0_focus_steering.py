"""Closed loop, no label anywhere: the focus steering (`ControllerConfig(steer="focus")`, the same
controller, Kalman filter and PID as `ease_focus_pid`) on EfficientNet-Lite0's ImageNet features,
with the predictor and the attention on Lite0's stride-16 stage (112 x 14 x 14) instead of its
last one (320 x 7 x 7), where `measure_focus_signals.py` found the person.

The predictor is the shipped per-cell LSTM design (112 in, 112 hidden), learning online
throughout, as the paper's does at test time, in two forms: as shipped (it predicts the next
map, learning rate 1e-3) and residual (`PredictorConfig.residual`: it predicts the change,
starting from "no change", learning rate 1e-4). Each first learns on two 20-s warm-up sessions
of its own steering (room seeds 900 and 901) and then runs the tuning seeds' 60-s sessions in
order, learning on. `stop` and `oracle_pid` run the same seeds beside it. The
twin's ground truth scores the sessions; nothing reads it while they run.

    .venv/bin/python benchmarks/measure_lite0_focus_steering.py [--scenarios room,hard] [--quick]

Writes benchmarks/results/lite0_focus_steering.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import torch
from common import finish

from ease_agent import checkpoint
from ease_agent.control.controller import ControllerConfig, EaseController
from ease_agent.evaluation.baselines import OraclePid, StopPolicy
from ease_agent.evaluation.episodes import ControllerPolicy, EpisodeTrace, run_episodes
from ease_agent.perception.encoder import LITE0, STRIDE_16, EncoderConfig
from ease_agent.perception.pipeline import Perception, PerceptionConfig
from ease_agent.perception.predictor import PredictorConfig
from ease_agent.shipped import DEFAULT_CHECKPOINT

TUNING_SEEDS = (30, 31, 32, 33)  # outside the headline table's 0-19, as the focus PID was tuned on

PREDICTORS = {"lite0_stride16_focus_pid": PredictorConfig(channels=112, hidden=112, learning_rate=1e-3),
              "lite0_stride16_residual_focus_pid": PredictorConfig(channels=112, hidden=112, residual=True)}


def lite0_focus_policy(name: str) -> ControllerPolicy:
    # The predictor and the attention on the stride-16 stage (`EncoderConfig.attended`); the
    # policy's features stay the last stage's (unused by the focus steering).
    perception = Perception(PerceptionConfig(
        encoder=EncoderConfig(weights="imagenet", architecture=LITE0, backend="torch", threads=1,
                              attended=STRIDE_16),
        predictor=PREDICTORS[name]))
    # The shipped checkpoint only lends the controller its primitives (and a policy it never asks).
    model = dataclasses.replace(checkpoint.load(DEFAULT_CHECKPOINT, threads=1), perception=perception)
    controller = EaseController(model, ControllerConfig(steer="focus"))
    return ControllerPolicy(name, controller)


def summary(traces: list[EpisodeTrace]) -> dict[str, object]:
    rewards = [t.score.reward for t in traces]
    return {"AR": round(statistics.mean(rewards), 1), "AR_each": [round(r, 1) for r in rewards],
            "kept": f"{sum(not t.score.lost for t in traces)}/{len(traces)}",
            "in_view": round(statistics.mean(t.in_view_share for t in traces), 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", default="room,hard")
    parser.add_argument("--predictors", default=",".join(PREDICTORS), help=f"from {', '.join(PREDICTORS)}")
    parser.add_argument("--quick", action="store_true", help="one short session, nothing written")
    args = parser.parse_args()
    torch.set_num_threads(1)
    frames, warm_up, seeds = (300, 150, TUNING_SEEDS[:1]) if args.quick else (1800, 600, TUNING_SEEDS)
    record: dict[str, object] = {"seeds": list(seeds), "frames": frames}
    for scenario in args.scenarios.split(","):
        cell: dict[str, object] = {}
        for name in args.predictors.split(","):
            started = time.monotonic()
            lite0 = lite0_focus_policy(name)
            run_episodes(lite0, "room", [900, 901], max_steps=warm_up)  # its own steering, no score kept
            ours = run_episodes(lite0, scenario, seeds, max_steps=frames)
            cell[name] = {**summary(ours), "seconds": round(time.monotonic() - started)}
        record[scenario] = {
            **cell, "stop": summary(run_episodes(StopPolicy(), scenario, seeds, max_steps=frames)),
            "oracle_pid": summary(run_episodes(OraclePid(), scenario, seeds, max_steps=frames))}
        print(scenario, record[scenario], flush=True)
    finish("lite0_focus_steering", record, quick=args.quick)


if __name__ == "__main__":
    main()
