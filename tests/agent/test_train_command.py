"""`ease train` end to end on a tiny budget: progress, checkpoints, resume, clear errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import torch

from ease_agent import checkpoint


def train(*arguments: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ease_cli.main", "train", *arguments], capture_output=True,
                          text=True, timeout=400)


def test_train_checkpoints_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "run"
    # A decision every frame: 35 frames of the default's every 4th hold too few for a replayed window.
    common = ["--variant", "hybrid", "--stage-one", "10", "--hidden", "32", "--replay", "500",
              "--epsilon-decay", "20", "--out", str(out), "--checkpoint-every", "15", "--threads", "1",
              "--action-repeat", "1", "--update-every", "4"]
    first = train("--steps", "30", *common)
    assert first.returncode == 0, first.stderr
    report = json.loads(first.stdout.strip().splitlines()[-1])
    assert report["steps"] == 30 and Path(report["checkpoint"]) == out / "agent.pt"
    assert "step/s" in first.stderr  # the progress bar
    model = checkpoint.load(out / "agent.pt")
    assert model.info["variant"] == "hybrid" and model.info["steps"] == 30 and model.action_repeat == 1
    # By default the encoder is Lite0's ImageNet weights (nothing from the twin), named by digest.
    encoder = model.perception.encoder.config
    assert (encoder.architecture, encoder.weights) == ("efficientnet_lite0", "imagenet")
    # ... the predictor and the attention on its stride-16 stage, the predictor residual.
    assert encoder.attended == "stride16" and model.perception.config.predictor.residual
    # Without --resume an existing run is not overwritten.
    again = train("--steps", "30", *common)
    assert again.returncode == 2 and "--resume" in again.stderr
    resumed = train("--steps", "45", "--resume", *common)
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming" in resumed.stderr and json.loads(resumed.stdout.splitlines()[-1])["steps"] == 45
    state = torch.load(out / "resume.pt", weights_only=False)
    assert state["progress"]["step"] == 45 and state["learner"]["updates"] > 0


def test_train_explains_bad_requests(tmp_path: Path) -> None:
    bad = train("--scenario", "moon", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "unknown scenario 'moon'" in bad.stderr
    stage = train("--steps", "10", "--stage-one", "50", "--out", str(tmp_path / "y"))
    assert stage.returncode == 2 and "stage one must fit" in stage.stderr
    if not torch.cuda.is_available():
        cuda = train("--device", "cuda", "--out", str(tmp_path / "z"))
        assert cuda.returncode == 2 and "no CUDA device" in cuda.stderr
    bearing = train("--target-bearing", "left", "--out", str(tmp_path / "v"))
    assert bearing.returncode == 2 and "LOW,HIGH in degrees" in bearing.stderr
    heading = train("--target-heading", "90,west", "--out", str(tmp_path / "t"))
    assert heading.returncode == 2 and "headings are degrees" in heading.stderr
    actions = train("--target-actions", "fly", "--out", str(tmp_path / "u"))
    assert actions.returncode == 2 and "comma-separated list of walk" in actions.stderr
    nothing = train("--steps", "10", "--stage-one", "5", "--resume", "--out", str(tmp_path / "w"))
    assert nothing.returncode == 2 and "nothing to resume" in nothing.stderr
    b0 = train("--encoder", "random", "--attend", "stride16", "--out", str(tmp_path / "s"))
    assert b0.returncode == 2 and "--attend stride16" in b0.stderr and "efficientnet_b0 attends its last" \
        in b0.stderr and "Traceback" not in b0.stderr


def test_train_options_are_the_configs_fields_with_the_configs_defaults() -> None:
    """Each option names a field of TrainConfig or DqnConfig, stays unset unless given (so the
    dataclass's default holds, written once), and sets exactly its field when given."""
    import argparse
    from dataclasses import fields

    from ease_agent.control.dqn import DqnConfig
    from ease_agent.training.trainer import TrainConfig
    from ease_cli.commands import train as command
    from ease_cli.options import given_fields

    for options, config in ((command.TRAIN_OPTIONS, TrainConfig), (command.DQN_OPTIONS, DqnConfig)):
        assert {o.field for o in options} <= {f.name for f in fields(config)}
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    unset = parser.parse_args([])
    assert given_fields(unset, command.TRAIN_OPTIONS) == {} == given_fields(unset, command.DQN_OPTIONS)
    args = parser.parse_args(["--steps", "99", "--hidden", "8", "--target-sync", "5",
                              "--learning-rate", "0.5"])
    assert given_fields(args, command.TRAIN_OPTIONS) == {"steps": 99}
    assert given_fields(args, command.DQN_OPTIONS) == {"hidden": 8, "target_sync_every": 5,
                                                        "learning_rate": 0.5}
    assert "default: TrainConfig.steps" in parser.format_help().replace("\n", " ").replace("  ", " ")
