"""`ease pretrain`: pretrain the encoder on labelled twin renders (the stand-in for ImageNet
weights where they cannot be downloaded) and write a state-dict file for `ease train --encoder`."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

from ease_cli.options import BusOptions, ConfigOption, UsageError, check_scenario, given_fields


def _scenarios(text: str) -> tuple[str, ...]:
    return tuple(name.strip() for name in text.split(",") if name.strip())


#: Options that set a PretrainConfig field; their defaults are the dataclass's own.
PRETRAIN_OPTIONS = tuple(ConfigOption(flag, field, kind, text, "PretrainConfig")
                         for flag, field, kind, text in (
    ("--scenarios", "scenarios", _scenarios, "scenarios to render, taken in turn, comma-separated"),
    ("--episodes", "episodes", int, "twin episodes to render"),
    ("--frames", "frames_per_episode", int, "labelled frames kept per episode"),
    ("--epochs", "epochs", int, "passes over the frames"),
    ("--batch", "batch", int, "frames per step"),
    ("--learning-rate", "learning_rate", float, "Adam's step size"),
    ("--seed", "seed", int, "the episodes' and the weights' seed"),
))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("runs/person_encoder.pt"),
                        help="state-dict file to write (default runs/person_encoder.pt)")
    for option in PRETRAIN_OPTIONS:
        option.add_to(parser)
    parser.add_argument("--threads", type=int, help="torch CPU threads")
    parser.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    import torch
    from tqdm import tqdm

    from ease_agent.perception.pretraining import PretrainConfig, pretrain, render_frames, save_weights

    try:
        config = PretrainConfig(**given_fields(args, PRETRAIN_OPTIONS))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    for name in config.scenarios:
        check_scenario(name)
    if args.out.exists() and not args.force:
        raise UsageError(f"{args.out} exists; add --force to overwrite it or choose another --out")
    if min(config.episodes, config.frames_per_episode, config.epochs, config.batch) < 1:
        raise UsageError("--episodes, --frames, --epochs and --batch must each be at least 1")
    if config.batch < 2:
        raise UsageError("--batch must be at least 2 (batch norm needs two samples)")
    if args.threads:
        torch.set_num_threads(args.threads)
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
