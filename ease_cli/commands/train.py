"""`ease train`: learn the policy in the twin (two stages: predictor only, then the TD loss too)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from ease_cli.options import (
    BusOptions,
    ConfigOption,
    UsageError,
    check_scenario,
    given_fields,
    parse_actions,
)

if TYPE_CHECKING:
    from ease_agent.perception.encoder import EncoderConfig


def _bearing_range(text: str) -> tuple[float, float]:
    try:
        low, high = (math.radians(float(part)) for part in text.split(","))
    except ValueError:
        message = f"a bearing range is LOW,HIGH in degrees, like -30,30, not {text!r}"
        raise argparse.ArgumentTypeError(message) from None
    return (low, high) if low <= high else (high, low)


def _headings(text: str) -> tuple[float, ...]:
    try:
        headings = tuple(math.radians(float(part)) for part in text.split(","))
    except ValueError:
        message = f"headings are degrees, comma-separated, like 90,-90, not {text!r}"
        raise argparse.ArgumentTypeError(message) from None
    return headings


def _train(flag: str, field: str, kind: Callable[[str], object], text: str) -> ConfigOption:
    return ConfigOption(flag, field, kind, text, "TrainConfig")


def _dqn(flag: str, field: str, kind: Callable[[str], object], text: str) -> ConfigOption:
    return ConfigOption(flag, field, kind, text, "DqnConfig")


#: Options that set a TrainConfig or DqnConfig field; their defaults are the dataclasses' own.
TRAIN_OPTIONS = (
    _train("--variant", "variant", str,
           "reward: ease (intrinsic), hybrid (+ tracking) or supervised (tracking)"),
    _train("--scenario", "scenario", str, "room, city, urban, office or hard"),
    _train("--steps", "steps", int, "camera frames in all"),
    _train("--stage-one", "stage_one_steps", int,
           "first frames that train only the predictor (random actions)"),
    _train("--seed", "seed", int, "the run's seed (the DQN's too)"),
    _train("--device", "device", str, "cpu, or cuda where there is one"),
    _train("--checkpoint-every", "checkpoint_every", int, "frames between checkpoints"),
    _train("--update-every", "update_every", int, "camera frames per learner update"),
    _train("--environments", "environments", int,
           "twin environments at once, each rendering and encoding in its own process"),
    _train("--action-repeat", "action_repeat", int,
           "frames each decision's primitive is held; perception runs on every frame"),
)
DQN_OPTIONS = (
    _dqn("--hidden", "hidden", int, "LSTM-QVal size (the paper's 1024)"),
    _dqn("--learning-rate", "learning_rate", float, "Adam's step size"),
    _dqn("--gamma", "gamma", float, "discount"),
    _dqn("--batch", "batch", int, "replayed sequences per update"),
    _dqn("--target-sync", "target_sync_every", int, "updates between target-network copies"),
    _dqn("--n-step", "n_step", int, "rewards summed before bootstrapping (1: the paper's one-step target)"),
    _dqn("--epsilon-decay", "epsilon_decay_steps", int,
         "steps over which epsilon falls to its end value, from the start of stage two"),
    _dqn("--replay", "replay_capacity", int, "replay buffer size"),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    for option in TRAIN_OPTIONS + DQN_OPTIONS:
        option.add_to(parser)
    parser.add_argument("--out", type=Path, help="run folder (default runs/train-VARIANT-SCENARIO)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out")
    parser.add_argument("--threads", type=int, help="torch CPU threads (of the learner)")
    parser.add_argument("--in-process", action="store_true",
                        help="run the environments in this process, one after the other (slower)")
    parser.add_argument("--encoder-backend", choices=("onnxruntime", "torch"), default="onnxruntime",
                        help="run the frozen encoder with ONNX Runtime (default, faster on CPU) or torch")
    parser.add_argument("--encoder", default="imagenet", metavar="imagenet|random|FILE",
                        help="the frozen encoder: imagenet (default: EfficientNet-Lite0's ImageNet weights "
                             "from its package; no label of the twin), random (a seeded random B0), or a "
                             "B0 state-dict file, such as `ease pretrain`'s twin-pretrained encoder, which "
                             "was supervised by the twin's person masks (kept in the checkpoint)")
    parser.add_argument("--attend", choices=("stride16", "last"),
                        help="the encoder stage the predictor learns on and the attention comes from: "
                             "Lite0's stride-16 stage (default with --encoder imagenet; where a label-free "
                             "error map finds the person) or the last stage, the policy's own features "
                             "(B0's only one)")
    curriculum = parser.add_argument_group("curriculum (simpler episodes than the scenario's own)")
    curriculum.add_argument("--episode-steps", type=int, help="end episodes after this many steps (500)")
    curriculum.add_argument("--target-bearing", type=_bearing_range, metavar="LOW,HIGH",
                            help="start the target at a bearing drawn from this range (degrees)")
    curriculum.add_argument("--target-heading", type=_headings, metavar="A,B",
                            help="the target starts facing one of these (degrees, the robot faces 0), "
                                 "e.g. 90,-90: walking across the view either way")
    curriculum.add_argument("--target-actions", type=parse_actions, metavar="A,B",
                            help="the target's repertoire, e.g. stop,wave (default: every action)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (logs instead)")


def _env_options(args: argparse.Namespace) -> dict[str, object]:
    options: dict[str, object] = {}
    if args.episode_steps:
        options["max_steps"] = args.episode_steps
    if args.target_bearing:
        options["target_bearing"] = args.target_bearing
    if args.target_actions:
        options["target_actions"] = args.target_actions
    if args.target_heading:
        options["target_heading"] = args.target_heading
    return options


def _encoder(choice: str, backend: str, attend: str | None) -> EncoderConfig:
    """--encoder: Lite0's ImageNet weights (attending its stride-16 stage unless --attend last),
    a seeded random B0, or a B0 state-dict file."""
    from ease_agent.perception.encoder import LAST, LITE0, STRIDE_16, EncoderConfig

    try:
        if choice == "imagenet":
            return EncoderConfig(weights="imagenet", architecture=LITE0, backend=backend,
                                 attended=attend or STRIDE_16)
        if choice != "random" and not Path(choice).is_file():
            raise UsageError(f"--encoder {choice} does not exist; give imagenet, random, or a state-dict "
                             "file (`ease pretrain` makes one)")
        return EncoderConfig(weights=choice, backend=backend, attended=attend or LAST)
    except ValueError as exc:  # --attend stride16 on B0
        raise UsageError(f"--attend {attend}: {exc}") from None


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    import torch

    from ease_agent.checkpoint import CheckpointError
    from ease_agent.control.dqn import DqnConfig
    from ease_agent.perception.encoder import EncoderWeightsError
    from ease_agent.perception.pipeline import PerceptionConfig
    from ease_agent.training.progress import ProgressBar
    from ease_agent.training.trainer import TrainConfig, Trainer

    train_fields, dqn_fields = given_fields(args, TRAIN_OPTIONS), given_fields(args, DQN_OPTIONS)
    if "scenario" in train_fields:
        check_scenario(train_fields["scenario"])
    device = train_fields.get("device", "cpu")
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise UsageError(f"--device {device}: this machine has no CUDA device; use --device cpu")
    if args.threads:
        torch.set_num_threads(args.threads)
    encoder = _encoder(args.encoder, args.encoder_backend, args.attend)
    try:
        if "seed" in train_fields:
            dqn_fields["seed"] = train_fields["seed"]
        config = TrainConfig(
            **train_fields, env_options=_env_options(args), perception=PerceptionConfig.for_encoder(encoder),
            environment_processes=not args.in_process, dqn=DqnConfig(**dqn_fields))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    out = args.out or Path("runs") / f"train-{config.variant}-{config.scenario}"
    if not args.resume and (out / "resume.pt").exists():
        raise UsageError(f"{out} already holds a run; add --resume to continue it or choose another --out")
    try:
        trainer = Trainer(config, out)
    except EncoderWeightsError as exc:
        raise UsageError(str(exc)) from None
    try:
        if args.resume:
            trainer.resume()
            print(f"ease train: resuming {out} at step {trainer.progress.step}", file=sys.stderr)
        bar = ProgressBar(config.steps, initial=trainer.progress.step, enabled=not args.no_progress)
        try:
            path = trainer.run(bar.update)
        except KeyboardInterrupt:
            path = trainer.save()
            print(f"\nease train: interrupted at step {trainer.progress.step}; saved, continue with --resume",
                  file=sys.stderr)
        finally:
            bar.close()
    except CheckpointError as exc:
        raise UsageError(str(exc)) from None
    finally:
        trainer.close()
    progress = trainer.progress
    print(json.dumps({"checkpoint": str(path), "steps": progress.step,
                      "episodes": len(progress.episode_scores), "seconds": round(progress.seconds, 1),
                      "recent_AR": progress.recent_ar()}))
    return 0
