"""The review log: a real .rrd file, read back with the rerun CLI; privacy keeps frames out."""

from __future__ import annotations

from pathlib import Path

import pytest
from rrd import printed, verified

from ease_agent.perception.boundaries import DetectorConfig
from ease_agent.perception.pipeline import Perception, PerceptionConfig
from ease_agent.perception.rerun_log import RerunLog


def write_log(path: Path, frames, privacy: bool) -> None:
    perception = Perception(PerceptionConfig(detector=DetectorConfig(window=8, lag=2, min_segment=5)))
    perception.calibrate(frames[:16])
    log = RerunLog(path, privacy=privacy)
    for i, frame in enumerate(frames[:24]):
        result = perception.step(frame, stamp_ns=1_700_000_000_000_000_000 + i * 33_333_333)
        log.log(result, frame, 1_700_000_000_000_000_000 + i * 33_333_333, perception.detector.last_signal)
    log.close()


@pytest.mark.parametrize("privacy", [True, False])
def test_the_rrd_reads_back_and_respects_privacy(tmp_path: Path, twin_frames, privacy) -> None:
    path = tmp_path / "agent.rrd"
    write_log(path, twin_frames, privacy)
    text = printed(path)
    for entity in ("curves/L_E", "curves/H_t", "camera/attention", "cell_error"):
        assert entity in text, entity
    assert ("camera/image" in text) is (not privacy)
    assert verified(path)
