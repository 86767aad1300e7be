"""`ease eval` as a user runs it: two short episodes per policy in two spawned workers, then a
complete results.json, report and plots read back."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2

EASE = str(Path(sys.executable).parent / "ease")
HEADLINE = {"AR_mean", "AR_std", "AL_mean", "AL_std", "in_view", "episodes"}
SEGMENTATION = {"f1_strict", "f1_relaxed", "iou", "acc"}


def ease_eval(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([EASE, "eval", "--no-progress", *args], capture_output=True, text=True, timeout=900)


def test_eval_writes_a_complete_report(tmp_path: Path) -> None:
    out = tmp_path / "eval"
    result = ease_eval("--policies", "ease,mil_pid,random,oracle_pid", "--scenarios", "room",
                       "--episodes", "2", "--max-steps", "45", "--workers", "2", "--out", str(out), "--json")
    assert result.returncode == 0, result.stderr
    printed = json.loads(result.stdout.strip().splitlines()[-1])
    rows = printed["policies"]
    assert set(rows) == {"ease", "mil_pid", "random", "oracle_pid"}
    for policy, by in rows.items():
        row = by["room"]
        expected = HEADLINE | (SEGMENTATION if policy == "ease" else set())
        assert set(row) == expected, policy
        assert row["episodes"] == 2 and row["AL_mean"] <= 45 and 0 <= row["in_view"] <= 1
    results = json.loads((out / "results.json").read_text())
    assert results["summary"] == printed
    assert results["config"]["seeds"] == [0, 1] and results["code_version"]
    ease_room = results["details"]["ease"]["room"]
    assert [e["seed"] for e in ease_room["per_episode"]] == [0, 1]
    assert set(ease_room["segmentation"]) == {"entropy", "raw_peaks", "mean_ratio"}
    entropy = ease_room["segmentation"]["entropy"]
    assert {"iou_positional", "iou_hungarian", "acc_positional", "acc_hungarian"} <= set(entropy)
    assert len(entropy["f1_strict_by_tolerance"]) == 14 and len(entropy["f1_relaxed_by_tolerance"]) == 31
    assert {"per_event", "coverage", "duplicates"} <= set(ease_room["summaries"])
    # The same seeds for every policy: the random and the oracle met the same first room.
    assert results["details"]["random"]["room"]["per_episode"][0]["seed"] == 0
    report = (out / "report.md").read_text()
    assert "Table II" in report and "Table I" in report and "| oracle_pid |" in report
    for name in ("ar", "trajectories", "entropy", "keyframes"):
        assert f"({name}.png)" in report
        image = cv2.imread(str(out / f"{name}.png"))
        assert image is not None and image.shape[0] > 100 and image.shape[1] > 100, name


def test_eval_explains_bad_requests(tmp_path: Path) -> None:
    unknown = ease_eval("--policies", "ease,teleport", "--out", str(tmp_path / "a"))
    assert unknown.returncode == 2 and "teleport" in unknown.stderr and "oracle_pid" in unknown.stderr
    scenario = ease_eval("--scenarios", "moon", "--out", str(tmp_path / "b"))
    assert scenario.returncode == 2 and "moon" in scenario.stderr
    missing = ease_eval("--checkpoint", f"ease={tmp_path / 'none.pt'}", "--out", str(tmp_path / "c"))
    assert missing.returncode == 2 and "does not exist" in missing.stderr
    variant = ease_eval("--checkpoint", f"oracle_pid={tmp_path / 'none.pt'}", "--out", str(tmp_path / "d"))
    assert variant.returncode == 2 and "checkpoints are for ease, hybrid, supervised" in variant.stderr
    assert "Traceback" not in unknown.stderr + scenario.stderr + missing.stderr + variant.stderr
