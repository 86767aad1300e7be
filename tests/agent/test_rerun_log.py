"""The review log: a real .rrd file, read back with the rerun CLI; privacy keeps frames out."""

from __future__ import annotations

from pathlib import Path

import pytest
from rrd import printed, verified

from ease_agent.perception.boundaries import DetectorConfig
from ease_agent.perception.pipeline import Perception, PerceptionConfig
from ease_agent.review.agent_log import RerunLog
from ease_agent.review.sample import ReviewSample


def write_log(path: Path, frames, privacy: bool) -> None:
    perception = Perception(PerceptionConfig(detector=DetectorConfig(window=8, lag=2, min_segment=5)))
    perception.calibrate(frames[:16])
    log = RerunLog(path, privacy=privacy)
    for i, frame in enumerate(frames[:24]):
        result = perception.step(frame, stamp_ns=1_700_000_000_000_000_000 + i * 33_333_333)
        log.log(ReviewSample(result, frame, 1_700_000_000_000_000_000 + i * 33_333_333,
                             perception.detector.last_signal, "forward", 1, 0.2, 0.0))
    log.close()


@pytest.mark.parametrize("privacy", [True, False])
def test_the_rrd_reads_back_and_respects_privacy(tmp_path: Path, twin_frames, privacy) -> None:
    path = tmp_path / "agent.rrd"
    write_log(path, twin_frames, privacy)
    text = printed(path)
    for entity in ("curves/L_E", "curves/H_t", "camera/attention", "cell_error", "control/primitive",
                   "control/sent/linear"):
        assert entity in text, entity
    assert ("camera/image" in text) is (not privacy)
    assert ("camera/notice" in text) is privacy  # says the camera is not recorded
    assert verified(path)
