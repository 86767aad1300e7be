"""The HOG people detector's grouping, on cases with known answers (the detection of a person in
the twin is in test_baselines.py)."""

from __future__ import annotations

import numpy as np
import pytest

from ease_agent.evaluation.hog import HogConfig, group


def test_grouping_merges_overlapping_hits_and_keeps_a_person_seen_once() -> None:
    boxes = np.array([[10, 10, 64, 128], [12, 10, 64, 128], [150, 10, 64, 128]], float)
    found = group(boxes, np.array([0.5, 0.9, 0.2]), HogConfig().group_eps)
    assert [(d.hits, round(d.score, 1), d.box[0]) for d in found] == [(2, 0.9, 11.0), (1, 0.2, 150.0)]


def test_a_bad_config_is_refused() -> None:
    with pytest.raises(ValueError, match="scale above 1"):
        HogConfig(scale=1.0)
