"""Boundary, segmentation and summary scores on hand-computed cases: empty predictions, all
wrong, perfect, duplicates near one boundary, boundaries at the first and last frame."""

from __future__ import annotations

import pytest

from ease_agent.evaluation.boundary_scores import RELAXED, match, mean_over
from ease_agent.evaluation.results import DETECTORS, fixed_interval_boundaries
from ease_agent.evaluation.segmentation import score, segments
from ease_agent.evaluation.summary_scores import summary_score
from ease_agent.perception.boundaries import DetectorConfig, detect


def test_boundary_scores_perfect_empty_wrong_and_duplicates() -> None:
    assert match([30, 90], [30, 90], 2).f1 == 1.0
    assert match([], [30, 90], 45).f1 == 0.0
    assert match([300, 400], [30, 90], 45) == match([300, 400], [30, 90], 2)  # all wrong at any tolerance
    assert match([300, 400], [30, 90], 45).hits == 0
    duplicates = match([29, 30, 31], [30], 5)  # three predictions for one boundary: one hit
    assert duplicates.hits == 1 and duplicates.precision == pytest.approx(1 / 3) and duplicates.recall == 1.0
    assert duplicates.f1 == pytest.approx(0.5)


def test_boundaries_at_the_first_and_last_frame_match_like_any_other() -> None:
    assert match([0, 99], [0, 99], 0).f1 == 1.0
    assert match([1, 98], [0, 99], 1).hits == 2
    assert match([1, 98], [0, 99], 0).hits == 0
    assert mean_over([0], [0], RELAXED).f1 == 1.0


def test_segments_ignore_boundaries_that_start_nothing() -> None:
    assert segments([0, 50, 100, 120], 100) == [(0, 50), (50, 100)]
    assert segments([], 10) == [(0, 10)]
    with pytest.raises(ValueError):
        segments([], 0)


def test_segmentation_perfect_and_empty() -> None:
    for matching in ("positional", "hungarian"):
        assert score([40, 70], [40, 70], 100, matching) == pytest.approx(
            type(score([], [], 1))(1.0, 1.0, matching))
    # No prediction: one segment over everything. It overlaps the first true segment [0, 50)
    # with IoU 50 / 100 = 0.5 and matches nothing else; accuracy 50 of 100 frames.
    empty = score([], [50], 100, "hungarian")
    assert (empty.iou, empty.accuracy) == (pytest.approx(0.25), pytest.approx(0.5))
    assert score([], [50], 100, "positional") == pytest.approx(type(empty)(0.25, 0.5, "positional"))


def test_an_early_spurious_boundary_breaks_positional_matching_only() -> None:
    # Predicted [0,10) [10,50) [50,100) against true [0,50) [50,100).
    positional = score([10, 50], [50], 100, "positional")
    # pairs ([0,50), [0,10)) IoU 10/50 and ([50,100), [10,50)) IoU 0: mean 0.1; 10 frames agree
    assert positional.iou == pytest.approx(0.1) and positional.accuracy == pytest.approx(0.1)
    hungarian = score([10, 50], [50], 100, "hungarian")
    # ([0,50), [10,50)) IoU 40/50 and ([50,100), [50,100)) IoU 1: mean 0.9; 90 frames agree
    assert hungarian.iou == pytest.approx(0.9) and hungarian.accuracy == pytest.approx(0.9)


def test_all_wrong_segmentation_scores_low() -> None:
    # True [0,50) [50,100); predicted [0,1) [1,99) [99,100): the big predicted segment straddles
    # both. Either best assignment pairs one true half with [1,99) (49 shared frames, IoU
    # 49 / (50 + 98 - 49)) and the other with a one-frame sliver (IoU 1 / 50).
    wrong = score([1, 99], [50], 100, "hungarian")
    assert wrong.iou == pytest.approx((49 / 99 + 1 / 50) / 2) and wrong.accuracy == pytest.approx(0.5)
    with pytest.raises(ValueError, match="matching"):
        score([], [], 10, "nearest")


def test_keyframe_summaries() -> None:
    # Events [0,50) [50,80) [80,100); keyframes 10 and 20 in the first, 90 in the last.
    summary = summary_score([10, 20, 90], [50, 80], 100)
    assert summary.per_event == pytest.approx(1.0)
    assert summary.coverage == pytest.approx(2 / 3)
    assert summary.duplicates == 1
    assert summary_score([], [50], 100).coverage == 0.0
    assert summary_score([0, 99], [50], 100).duplicates == 0  # the first and last frame
    with pytest.raises(ValueError, match="outside"):
        summary_score([100], [50], 100)


def test_offline_detection_names_frames_by_their_index() -> None:
    # Flat error with one burst: the entropy detector needs a full window (30 frames) first, and
    # the raw-peak detector finds the burst at its own frame.
    errors: list[float | None] = [None] + [1.0] * 59 + [50.0] + [1.0] * 40
    raw = detect(errors, DetectorConfig(kind="raw_peaks"))
    assert [b.frame for b in raw] == [60]
    assert all(b.frame >= 30 for b in detect(errors))


def test_the_fixed_interval_baseline_cuts_as_many_equal_segments_as_the_truth_has() -> None:
    assert fixed_interval_boundaries([50], 100) == [50]  # equal true segments: it is perfect
    assert score(fixed_interval_boundaries([50], 100), [50], 100).iou == 1.0
    assert fixed_interval_boundaries([10, 20], 100) == [33, 67]  # three segments of a third each
    assert fixed_interval_boundaries([], 90) == [] and fixed_interval_boundaries([0, 90, 200], 90) == []
    # Unequal true segments: it is no longer perfect, and a detector that finds them beats it.
    fixed = score(fixed_interval_boundaries([10, 20], 100), [10, 20], 100)
    assert fixed.iou < score([10, 20], [10, 20], 100).iou == 1.0
    # Beside the paper's entropy detector, and raw-error peaks (the perception baseline).
    assert DETECTORS[0] == "entropy" and {"raw_peaks", "fixed_interval"} <= set(DETECTORS)
