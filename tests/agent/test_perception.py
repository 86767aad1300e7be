"""The perception pipeline's parts: predictor, attention, boundary detectors, summariser, and the
whole on twin frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from ease_agent.perception.boundaries import BoundaryDetector, DetectorConfig, entropy
from ease_agent.perception.error_map import attention
from ease_agent.perception.pipeline import Perception
from ease_agent.perception.predictor import EventPredictor, PredictorConfig
from ease_agent.perception.summary import Summariser

# Learns, trains or compares learned behaviour: the suite runs it again under other CPU kernels.
pytestmark = pytest.mark.learning


def test_predictor_learns_a_still_scene_online() -> None:
    predictor = EventPredictor(PredictorConfig(channels=16, hidden=16, learning_rate=1e-2))
    still = torch.randn(16, 7, 7)
    assert predictor.step(still) is None  # nothing predicted yet
    errors = [predictor.step(still).total_error for _ in range(200)]
    assert errors[-1] < 0.05 * errors[0]  # a still scene becomes predictable
    surprise = predictor.step(torch.randn(16, 7, 7))
    assert surprise.total_error > 10 * errors[-1]  # and a change is a surprise
    assert surprise.cell_error.shape == (7, 7)


def test_a_residual_predictor_starts_from_no_change_and_learns_a_steady_drift() -> None:
    """`residual`: before it has learnt, its error is exactly where the features changed (the
    frame difference), on a 14 x 14 map as well; then it learns a change that repeats."""
    torch.manual_seed(1)
    predictor = EventPredictor(PredictorConfig(channels=16, hidden=16, learning_rate=1e-2, residual=True))
    first, second = torch.randn(16, 14, 14), torch.randn(16, 14, 14)
    predictor.step(first)
    step = predictor.step(second)
    assert torch.allclose(step.cell_error, ((second - first) ** 2).sum(dim=0))
    shipped = EventPredictor(PredictorConfig(channels=16, hidden=16))  # predicts the map: not "no change"
    shipped.step(first)
    assert not torch.allclose(shipped.step(second).cell_error, step.cell_error)
    drift, frame = 0.1 * torch.randn(16, 14, 14), torch.randn(16, 14, 14)
    errors = []
    for _ in range(300):
        frame = frame + drift
        errors.append(predictor.step(frame).total_error)
    # errors[1]: the drift alone, unpredicted ("no change"); measured 0.15 of it after 300 frames.
    assert errors[-1] < 0.35 * errors[1], (errors[1], errors[-1])


def test_predictor_checkpoint_round_trips(tmp_path: Path) -> None:
    predictor = EventPredictor(PredictorConfig(channels=8, hidden=8))
    for _ in range(5):
        predictor.step(torch.randn(8, 7, 7))
    predictor.save(tmp_path / "lstm.pt")
    restored = EventPredictor(PredictorConfig(channels=8, hidden=8, seed=9))
    restored.load(tmp_path / "lstm.pt")
    for a, b in zip(predictor.model.parameters(), restored.model.parameters(), strict=True):
        assert torch.equal(a, b)
    assert restored.updates == 4


def test_attention_points_at_the_most_surprising_cell() -> None:
    errors = torch.ones(7, 7)
    errors[2, 5] = 8.0
    focus = attention(errors, width=224, height=224, tau=1.0)
    assert focus.cell == (2, 5) and float(focus.alpha.sum()) == pytest.approx(1.0)
    assert focus.point == pytest.approx((5.5 * 32, 2.5 * 32))
    sharper = attention(errors, 224, 224, tau=0.5)
    assert float(sharper.alpha[2, 5]) > float(focus.alpha[2, 5])  # lower tau, sharper attention
    with pytest.raises(ValueError):
        attention(errors, 224, 224, tau=0.0)


def test_entropy_of_normalised_errors() -> None:
    assert entropy([1.0, 1.0, 1.0, 1.0]) == pytest.approx(np.log(4))
    assert entropy([1.0, 0.0, 0.0]) == 0.0


def _errors_with_events(starts: list[int], length: int, seed: int = 0) -> list[float]:
    """Low, noisy error, with a burst as each new event starts (the predictor is surprised)."""
    rng = np.random.default_rng(seed)
    errors = list(1.0 + 0.2 * rng.random(length))
    for start in starts:
        for k in range(6):
            errors[start + k] += 6.0 * (6 - k) / 6
    return errors


@pytest.mark.parametrize("kind", ["entropy", "raw_peaks", "mean_ratio"])
def test_detectors_find_boundaries_causally_and_respect_the_minimum_segment(kind: str) -> None:
    starts = [60, 140, 220]
    detector = BoundaryDetector(DetectorConfig(kind=kind, min_segment=30))
    found = []
    for frame, error in enumerate(_errors_with_events(starts, 300)):
        boundary = detector.update(error)
        if boundary is not None:
            assert boundary.frame <= frame  # never from the future
            assert frame - boundary.frame <= detector.config.lag  # known soon after
            found.append(boundary.frame)
    assert all(b - a >= 30 for a, b in zip(found, found[1:], strict=False))
    for start in starts:
        assert any(abs(b - start) <= 20 for b in found), (kind, found)


def test_the_summariser_keeps_one_frame_and_gives_one_keyframe_per_segment() -> None:
    summariser = Summariser()
    rng = np.random.default_rng(1)
    keyframes, errors = [], {}
    for frame in range(90):
        error = float(rng.random()) + (0 if frame % 30 else 5)
        errors[frame] = error
        if frame and frame % 30 == 0:
            keyframes.append(summariser.close_segment(frame))
        image = np.full((16, 16, 3), frame, np.uint8)
        summariser.observe(frame, frame * 1000, error, image)
        assert summariser.frames_held <= 1
    assert [k.event_index for k in keyframes] == [0, 1]
    for keyframe in keyframes:
        segment = range(keyframe.segment_start, keyframe.segment_end + 1)
        assert keyframe.frame == min(segment, key=errors.__getitem__)
        assert keyframe.jpeg[:3] == b"\xff\xd8\xff"


def test_the_pipeline_runs_on_twin_frames(twin_frames) -> None:
    perception = Perception()
    assert perception.calibrate(twin_frames[:32]) == 32
    results = [perception.step(frame, stamp_ns=i) for i, frame in enumerate(twin_frames)]
    assert results[0].error is None and all(r.error is not None for r in results[1:])
    assert all(r.features.shape == (320, 7, 7) for r in results)
    focus = results[-1].attention
    assert focus is not None and 0 <= focus.point[0] <= 224 and 0 <= focus.point[1] <= 224
    assert perception.predictor.updates == len(twin_frames) - 1
