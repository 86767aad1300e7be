"""Pretraining the encoder on labelled twin renders (`ease pretrain`): labels that say where the
person is, a split by episode, weights that load where ImageNet's would, that a checkpoint keeps
whole, and that learn to find the person."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from ease_agent import checkpoint
from ease_agent.control.q_network import LstmQNetwork
from ease_agent.perception.encoder import EMBEDDED, EncoderConfig, FeatureEncoder
from ease_agent.perception.pipeline import Perception, PerceptionConfig
from ease_agent.perception.pretraining import (
    LabelledFrames,
    PretrainConfig,
    pretrain,
    render_frames,
    save_weights,
    split,
)

# Learns, trains or compares learned behaviour: the suite runs it again under other CPU kernels.
pytestmark = pytest.mark.learning

SMALL = PretrainConfig(scenarios=("room",), episodes=3, frames_per_episode=8, frame_stride=2, epochs=1,
                       batch=8, held_out=0.34, input_size=96)


@pytest.fixture(scope="module")
def frames() -> LabelledFrames:
    return render_frames(SMALL)


def test_labels_say_where_the_person_is_on_the_feature_grid(frames: LabelledFrames) -> None:
    assert frames.images.shape == (24, 96, 96, 3) and frames.occupancy.shape == (24, 3, 3)
    assert 0.0 <= frames.occupancy.min() and frames.occupancy.max() <= 1.0
    assert (frames.occupancy.sum(axis=(1, 2)) > 0).any()  # the person is in some frames
    assert sorted(set(frames.episode.tolist())) == [0, 1, 2]
    again = render_frames(SMALL)  # seeded: the same frames and labels
    assert np.array_equal(again.images, frames.images) and np.array_equal(again.occupancy, frames.occupancy)


def test_the_split_keeps_whole_episodes_apart(frames: LabelledFrames) -> None:
    train, held = split(frames, 0.34, seed=0)
    assert len(train) + len(held) == len(frames.images) and len(held) == 8
    assert not set(frames.episode[train]) & set(frames.episode[held])


def test_pretrained_weights_load_as_the_encoder_and_a_checkpoint_keeps_them(
        frames: LabelledFrames, tmp_path: Path, twin_frames) -> None:  # type: ignore[no-untyped-def]
    state, before, after = pretrain(frames, SMALL)
    assert before.frames == after.frames == 8
    assert all(key.startswith("features.") for key in state)
    path = tmp_path / "person_encoder.pt"
    save_weights(path, state)
    frame = twin_frames[10]
    trained = FeatureEncoder(EncoderConfig(weights=str(path)))
    random_features = FeatureEncoder().encode(frame)
    assert not torch.allclose(trained.encode(frame), random_features, atol=1e-3)
    # An agent trained on these weights keeps them whole: it needs no encoder file to run.
    perception = Perception(PerceptionConfig(encoder=EncoderConfig(weights=str(path))))
    agent = tmp_path / "agent.pt"
    checkpoint.save(agent, checkpoint.AgentModel(perception, LstmQNetwork(hidden=16)), compact=True)
    path.unlink()
    loaded = checkpoint.load(agent)
    assert loaded.perception.config.encoder.weights == EMBEDDED
    restored = loaded.perception.encoder.encode(frame)
    assert torch.allclose(restored, trained.encode(frame), atol=0.05, rtol=0.02)
    # ... and saving the loaded agent again keeps them still.
    checkpoint.save(tmp_path / "again.pt", loaded, compact=True)
    assert "state" in torch.load(tmp_path / "again.pt", weights_only=True)["encoder"]


@pytest.mark.timeout(600)
def test_pretraining_learns_to_find_the_person() -> None:
    config = PretrainConfig(scenarios=("room", "office"), episodes=12, frames_per_episode=20, epochs=12,
                            batch=16, held_out=0.25, input_size=96, learning_rate=2e-3)
    labelled = render_frames(config)
    _, before, after = pretrain(labelled, config)
    # On episodes it never saw, where the person is gets far better said. Measured with the moving
    # target that starts anywhere within 30 degrees: 1.18 -> 0.61 (AVX-512) and 0.58 (default
    # kernels) after 12 epochs; 6 epochs reached only 0.88 of the start.
    assert after.frames == before.frames == 60
    assert after.loss < 0.75 * before.loss, (before, after)


def ease(*arguments: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ease_cli.main", *arguments], capture_output=True, text=True,
                          timeout=400)


def test_ease_pretrain_writes_weights_that_ease_train_takes(tmp_path: Path) -> None:
    out = tmp_path / "enc.pt"
    done = ease("pretrain", "--episodes", "2", "--frames", "4", "--epochs", "1", "--batch", "4",
                "--scenarios", "room", "--threads", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["weights"] == str(out) and report["frames"] == 8 and out.is_file()
    assert set(report["after"]) >= {"loss", "presence_accuracy", "side_accuracy", "column_accuracy"}
    assert "render" in done.stderr and "train" in done.stderr  # the progress bars
    again = ease("pretrain", "--out", str(out))
    assert again.returncode == 2 and "--force" in again.stderr
    trained = ease("train", "--steps", "12", "--stage-one", "6", "--hidden", "16", "--replay", "200",
                   "--epsilon-decay", "6", "--threads", "1", "--no-progress", "--encoder", str(out),
                   "--out", str(tmp_path / "run"))
    assert trained.returncode == 0, trained.stderr
    assert "state" in torch.load(tmp_path / "run" / "agent.pt", weights_only=True)["encoder"]


def test_bad_pretrain_and_encoder_requests_are_explained(tmp_path: Path) -> None:
    scenario = ease("pretrain", "--scenarios", "moon", "--out", str(tmp_path / "a.pt"))
    assert scenario.returncode == 2 and "unknown scenario 'moon'" in scenario.stderr
    small = ease("pretrain", "--batch", "1", "--out", str(tmp_path / "b.pt"))
    assert small.returncode == 2 and "at least 2" in small.stderr
    missing = ease("train", "--encoder", str(tmp_path / "no.pt"), "--out", str(tmp_path / "r"))
    assert missing.returncode == 2 and "ease pretrain" in missing.stderr
    junk = tmp_path / "junk.pt"
    torch.save({"features.0.weight": torch.zeros(1)}, junk)
    unfit = ease("train", "--encoder", str(junk), "--out", str(tmp_path / "s"))
    assert unfit.returncode == 2 and "does not fit EfficientNet-B0" in unfit.stderr
