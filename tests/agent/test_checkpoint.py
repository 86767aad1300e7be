"""The agent checkpoint: everything the running agent needs, round-tripped; clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from ease_agent import checkpoint
from ease_agent.control.q_network import LstmQNetwork
from ease_agent.perception.encoder import LITE0, STRIDE_16
from ease_agent.perception.pipeline import Perception
from sim_twin.task.primitives import PrimitiveConfig


def model(twin_frames) -> checkpoint.AgentModel:  # type: ignore[no-untyped-def]
    perception = Perception()
    perception.calibrate(twin_frames[:16])
    for frame in twin_frames[:5]:
        perception.step(frame)
    torch.manual_seed(3)
    return checkpoint.AgentModel(perception, LstmQNetwork(hidden=64), PrimitiveConfig(linear_scale=0.2),
                                 {"variant": "ease", "steps": 5})


@pytest.mark.parametrize("compact", [False, True])
def test_round_trip(tmp_path: Path, twin_frames, compact: bool) -> None:  # type: ignore[no-untyped-def]
    saved = model(twin_frames)
    path = tmp_path / "agent.pt"
    checkpoint.save(path, saved, compact=compact)
    loaded = checkpoint.load(path)
    assert loaded.info == {"variant": "ease", "steps": 5} and loaded.primitives.linear_scale == 0.2
    assert loaded.network.lstm.hidden_size == 64
    tolerance = 2e-3 if compact else 0.0
    for a, b in zip(saved.network.state_dict().values(), loaded.network.state_dict().values(), strict=True):
        assert torch.allclose(a, b, atol=tolerance, rtol=tolerance)
    # The recalibrated encoder comes back: the same frame gives (nearly) the same features.
    frame = twin_frames[20]
    before, after = saved.perception.encoder.encode(frame), loaded.perception.encoder.encode(frame)
    assert torch.allclose(before, after, atol=0.05 if compact else 1e-5)
    assert not torch.allclose(Perception().encoder.encode(frame), after, atol=0.05)  # not just the seed


def test_compact_checkpoints_are_about_half_the_size(tmp_path: Path, twin_frames) -> None:  # type: ignore[no-untyped-def]
    saved = model(twin_frames)
    checkpoint.save(tmp_path / "full.pt", saved)
    checkpoint.save(tmp_path / "compact.pt", saved, compact=True)
    ratio = (tmp_path / "compact.pt").stat().st_size / (tmp_path / "full.pt").stat().st_size
    assert 0.4 < ratio < 0.6


def test_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(checkpoint.CheckpointError, match="does not exist; train one"):
        checkpoint.load(tmp_path / "missing.pt")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint")
    with pytest.raises(checkpoint.CheckpointError, match="not a readable checkpoint"):
        checkpoint.load(garbage)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(checkpoint.CheckpointError, match="not an EASE agent checkpoint"):
        checkpoint.load(other)


@pytest.mark.parametrize("variant", ["ease", "hybrid", "supervised"])
def test_the_shipped_checkpoints_load(variant: str) -> None:
    from ease_agent.shipped import DEFAULT_CHECKPOINT, shipped

    path = shipped(variant)
    loaded = checkpoint.load(path)
    assert (loaded.info["variant"], loaded.info["scenario"]) == (variant, "room") and loaded.info["steps"] > 0
    assert path.stat().st_size < 2 * 2**20  # small enough to commit: the encoder is named, not stored
    # No label of the twin in the perception of any of them: Lite0's ImageNet weights (from its
    # package, named by digest), the predictor and the attention on its stride-16 stage.
    encoder = loaded.perception.config.encoder
    assert (encoder.weights, encoder.architecture, encoder.attended) == ("imagenet", LITE0, STRIDE_16)
    assert loaded.perception.config.predictor.channels == 112 and loaded.perception.config.predictor.residual
    assert DEFAULT_CHECKPOINT == shipped("ease")
