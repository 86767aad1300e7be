"""The frozen EfficientNet-B0 encoder: shapes, frozen weights, weights from a file, BN recalibration."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import torchvision

from ease_agent import checkpoint
from ease_agent.perception.encoder import (
    FEATURE_SHAPE,
    EncoderConfig,
    EncoderWeightsError,
    FeatureEncoder,
)

# Learns, trains or compares learned behaviour: the suite runs it again under other CPU kernels.
pytestmark = pytest.mark.learning


@pytest.fixture(scope="module")
def encoder() -> FeatureEncoder:
    return FeatureEncoder(EncoderConfig(seed=3))


def test_features_are_320_by_7_by_7_and_the_encoder_is_frozen(encoder, twin_frames) -> None:
    features = encoder.encode(twin_frames[:2])
    assert features.shape == (2, *FEATURE_SHAPE) and features.dtype == torch.float32
    big = np.zeros((480, 640, 3), np.uint8)  # any size is resized to the input size first
    assert encoder.encode(big).shape == (1, *FEATURE_SHAPE)
    assert not any(p.requires_grad for p in encoder.net.parameters()) and not encoder.net.training


def test_weights_load_from_a_state_dict_file(tmp_path: Path, twin_frames) -> None:
    torch.manual_seed(42)
    reference = torchvision.models.efficientnet_b0(weights=None)
    for name, state in (("model.pt", reference.state_dict()),
                        ("features.pt", reference.features.state_dict())):
        torch.save(state, tmp_path / name)
        loaded = FeatureEncoder(EncoderConfig(weights=str(tmp_path / name)))
        with torch.inference_mode():
            expected = reference.features[:8].eval()(loaded.preprocess(twin_frames[0]))
        assert relative_difference(loaded.encode(twin_frames[0]), expected) < 1e-4
    other = FeatureEncoder(EncoderConfig(seed=1)).encode(twin_frames[0])
    assert relative_difference(other, expected) > 0.1  # other weights, other features


def relative_difference(a: torch.Tensor, b: torch.Tensor) -> float:
    """Largest difference relative to b's scale (random weights give tiny features)."""
    return float((a - b).abs().max() / b.abs().max())


def test_weights_that_do_not_fit_or_do_not_exist_are_explained(tmp_path: Path) -> None:
    torch.save({"conv.weight": torch.zeros(3)}, tmp_path / "other.pt")
    with pytest.raises(EncoderWeightsError, match="does not fit EfficientNet-B0"):
        FeatureEncoder(EncoderConfig(weights=str(tmp_path / "other.pt")))
    with pytest.raises(EncoderWeightsError, match="do not exist"):
        FeatureEncoder(EncoderConfig(weights=str(tmp_path / "missing.pt")))


def test_batchnorm_recalibration_makes_random_features_well_scaled(twin_frames) -> None:
    encoder = FeatureEncoder(EncoderConfig(seed=0))
    before = encoder.encode(twin_frames[40:48])
    assert float(before.std()) < 1e-6  # random weights with default statistics: collapsed
    assert encoder.recalibrate_batchnorm(twin_frames[:40]) == 40
    after = encoder.encode(twin_frames[40:48])
    assert 0.1 < float(after.std()) < 10 and torch.isfinite(after).all()
    assert not encoder.net.training


def test_the_onnxruntime_backend_gives_the_torch_features(twin_frames, small_checkpoint) -> None:  # type: ignore[no-untyped-def]
    # A seeded random B0 recalibrated in the twin, from its checkpoint (Lite0's ImageNet weights
    # through ONNX Runtime are tested in test_lite0_encoder.py, within 1e-4). Random weights are
    # badly conditioned: features up to about 90 and, under torch's portable kernels, ORT within
    # 1.1e-4 of that scale (measured in CI); weights that do not match are off by the scale itself.
    torch_model = checkpoint.load(small_checkpoint, backend="torch").perception.encoder
    onnx_model = checkpoint.load(small_checkpoint, backend="onnxruntime").perception.encoder
    for frame in twin_frames[:3]:
        expected, got = torch_model.encode(frame), onnx_model.encode(frame)
        assert got.shape == expected.shape == (1, 320, 7, 7)
        assert float((got - expected).abs().max()) < 1e-3 * float(expected.abs().max())
    batch = onnx_model.encode(twin_frames[:4])  # a batch, as recalibration uses
    assert batch.shape == (4, 320, 7, 7)
    # After the weights change (recalibration), the session follows them. Statistics from 8
    # frames leave some channels' variance tiny, which magnifies float differences (measured
    # 1.0e-4 of the scale); a stale session would be off by the features' own size.
    before = onnx_model.encode(twin_frames[5])
    onnx_model.recalibrate_batchnorm(twin_frames[:8], batch_size=4)
    torch_model.net.load_state_dict(onnx_model.net.state_dict())
    expected, got = torch_model.encode(twin_frames[5]), onnx_model.encode(twin_frames[5])
    assert float((got - expected).abs().max()) < 1e-3 * float(expected.abs().max())
    assert float((before - expected).abs().max()) > 0.1 * float(expected.abs().max())


def test_an_unknown_backend_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown encoder backend 'tensorrt'"):
        EncoderConfig(backend="tensorrt")

