"""`ease pretrain`: pretrain the encoder on labelled twin renders (the stand-in for ImageNet
weights where they cannot be downloaded) and write a state-dict file for `ease train --encoder`."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

from ease_cli.options import BusOptions, UsageError, check_scenario


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("runs/person_encoder.pt"),
                        help="state-dict file to write (default runs/person_encoder.pt)")
    parser.add_argument("--scenarios", default="room,city,urban,office", metavar="A,B",
                        help="scenarios to render, taken in turn (default all four)")
    parser.add_argument("--episodes", type=int, default=64, help="twin episodes to render")
    parser.add_argument("--frames", type=int, default=60, help="labelled frames kept per episode")
    parser.add_argument("--epochs", type=int, default=3)
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--learning-rate", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, help="torch CPU threads")
    parser.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    import torch
    from tqdm import tqdm

    from ease_agent.perception.pretraining import PretrainConfig, pretrain, render_frames, save_weights

    scenarios = tuple(name.strip() for name in args.scenarios.split(",") if name.strip())
    for name in scenarios:
        check_scenario(name)
    if args.out.exists() and not args.force:
        raise UsageError(f"{args.out} exists; add --force to overwrite it or choose another --out")
    if min(args.episodes, args.frames, args.epochs, args.batch) < 1:
        raise UsageError("--episodes, --frames, --epochs and --batch must each be at least 1")
    if args.batch < 2:
        raise UsageError("--batch must be at least 2 (batch norm needs two samples)")
    if args.threads:
        torch.set_num_threads(args.threads)
    config = PretrainConfig(scenarios=scenarios, episodes=args.episodes, frames_per_episode=args.frames,
                            epochs=args.epochs, batch=args.batch, learning_rate=args.learning_rate,
                            seed=args.seed)
    bars: dict[str, tqdm] = {}

    def progress(stage: str, done: int, total: int) -> None:
        unit = "episode" if stage == "render" else "batch"
        bar = bars.setdefault(stage, tqdm(total=total, desc=stage, unit=unit, disable=args.no_progress))
        bar.update(done - bar.n)

    try:
        frames = render_frames(config, progress)
        state, before, after = pretrain(frames, config, progress)
    finally:
        for bar in bars.values():
            bar.close()
    save_weights(args.out, state)
    print(f"ease pretrain: wrote {args.out}; train on it with `ease train --encoder {args.out}`",
          file=sys.stderr)
    print(json.dumps({"weights": str(args.out), "frames": len(frames.images),
                      "before": asdict(before), "after": asdict(after)}))
    return 0
