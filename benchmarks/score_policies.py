"""Tracking scores of the trained checkpoints against a random policy, in the same AD-VAT
episodes of the twin (same seeds, lock-step): AR and AL mean and standard deviation, and the
share of frames with the person in view. Until `ease eval` lands with the evaluation issue, this
is how docs/control.md's figures for the shipped checkpoints are produced.

    .venv/bin/python benchmarks/score_policies.py CHECKPOINT... [--episodes 2] [--quick]

Writes benchmarks/results/policies.json (not with --quick).
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import torch
from common import finish

from ease_agent import checkpoint
from ease_agent.control.controller import EaseController
from ease_agent.evaluation.episodes import controller_policy, random_policy, run_episodes
from ease_agent.evaluation.tracking import summarise


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoints", type=Path, nargs="+")
    parser.add_argument("--scenario", default="room")
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    seeds = list(range(100, 100 + (1 if args.quick else args.episodes)))
    options = {"max_steps": 50} if args.quick else {}
    policies = {"random": random_policy(0)}
    for path in args.checkpoints:
        model = checkpoint.load(path)
        policies[f"{path.stem} ({model.info.get('variant')}, {model.info.get('steps')} steps)"] = \
            controller_policy(EaseController(model))
    scores: dict[str, dict[str, float]] = {}
    for name, policy in policies.items():
        results = run_episodes(policy, args.scenario, seeds, **options)
        summary = summarise([r.score for r in results])
        scores[name] = {"AR": round(summary.ar_mean, 1), "AR_std": round(summary.ar_std, 1),
                        "AL": round(summary.al_mean, 1), "AL_std": round(summary.al_std, 1),
                        "in_view": round(statistics.fmean(r.in_view for r in results), 3)}
        print(name, scores[name], flush=True)
    record = {"scenario": args.scenario, "seeds": seeds, "policies": scores}
    finish("policies", record, quick=args.quick, torch=torch.__version__)


if __name__ == "__main__":
    main()
