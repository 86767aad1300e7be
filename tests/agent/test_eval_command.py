"""`ease eval` as a user runs it: two short episodes per policy in two spawned workers, then a
complete results.json, report and plots read back; the headline's intervals, both horizons and
the survival curve."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import pytest
import torch
from processes import alive, children_of
from waiting import wait_for

from ease_agent.evaluation.policies import model_identity, policy_model

EASE = str(Path(sys.executable).parent / "ease")
HEADLINE = {"episodes", "session", "advat"}
HORIZON = {"steps", "AR", "AL", "in_view", "kept"}
SEGMENTATION = {"f1_strict", "f1_relaxed", "iou", "acc", "iou_fixed_interval", "acc_fixed_interval"}


def ease_eval(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([EASE, "eval", "--no-progress", *args], capture_output=True, text=True, timeout=900)


def test_eval_writes_a_complete_report(tmp_path: Path) -> None:
    out = tmp_path / "eval"
    # --max-steps: the old name of --frames still works.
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
        assert set(row["session"]) == HORIZON and row["session"]["steps"] == row["advat"]["steps"] == 45
        assert row["episodes"] == 2 and row["session"]["AL"]["mean"] <= 45
        assert 0 <= row["session"]["in_view"]["mean"] <= 1
    results = json.loads((out / "results.json").read_text())
    assert results["summary"] == printed
    assert results["config"]["seeds"] == [0, 1] and results["code_version"]
    assert results["config"]["frames"] == 45
    ease_room = results["details"]["ease"]["room"]
    assert [e["seed"] for e in ease_room["per_episode"]] == [0, 1]
    assert set(ease_room["segmentation"]) == {"entropy", "raw_peaks", "mean_ratio", "fixed_interval"}
    entropy = ease_room["segmentation"]["entropy"]
    assert {"iou_positional", "iou_hungarian", "acc_positional", "acc_hungarian"} <= set(entropy)
    assert len(entropy["f1_strict_by_tolerance"]) == 14 and len(entropy["f1_relaxed_by_tolerance"]) == 31
    assert {"per_event", "coverage", "duplicates"} <= set(ease_room["summaries"])
    # The same seeds for every policy: the random and the oracle met the same first room.
    assert results["details"]["random"]["room"]["per_episode"][0]["seed"] == 0
    report = (out / "report.md").read_text()
    assert "Table II" in report and "Table I" in report and "| oracle_pid |" in report
    assert "## At a glance" in report and re.search(r"\| -?\d+ \[-?\d+, -?\d+\] · [0-2]/2 \|", report)
    assert "| ease (fixed_interval) |" in report
    for name in ("ar", "survival", "trajectories", "entropy", "keyframes"):
        assert f"({name}.png)" in report
        image = cv2.imread(str(out / f"{name}.png"))
        assert image is not None and image.shape[0] > 100 and image.shape[1] > 100, name


def test_eval_reports_intervals_over_both_horizons(tmp_path: Path) -> None:
    out = tmp_path / "eval"
    result = ease_eval("--policies", "stop,oracle_pid", "--episodes", "2", "--frames", "60", "--workers", "2",
                       "--out", str(out), "--json")
    assert result.returncode == 0, result.stderr
    printed = json.loads(result.stdout.strip().splitlines()[-1])
    for policy in ("stop", "oracle_pid"):
        row = printed["policies"][policy]["room"]
        assert set(row) == HEADLINE and row["episodes"] == 2
        for name in ("session", "advat"):
            horizon = row[name]
            assert set(horizon) == HORIZON and horizon["steps"] == 60  # shorter than 500: both the whole run
            for figure in ("AR", "AL", "in_view"):
                estimate = horizon[figure]
                assert set(estimate) == {"mean", "std", "ci95"}
                low, high = estimate["ci95"]
                assert low <= estimate["mean"] <= high and estimate["std"] >= 0
            kept = horizon["kept"]
            assert set(kept) == {"share", "count", "ci95"} and kept["share"] == kept["count"] / 2
            assert 0 <= kept["ci95"][0] <= kept["share"] <= kept["ci95"][1] <= 1
    details = json.loads((out / "results.json").read_text())["details"]
    survival = details["stop"]["room"]["horizons"]["session"]["survival"]
    assert survival["step"][0] == 0 and survival["share"][0] == 1.0
    episode = details["oracle_pid"]["room"]["per_episode"][0]
    assert set(episode) == {"seed", "session", "advat"} and set(episode["session"]) == {
        "AR", "AL", "lost", "kept", "in_view"}
    report = (out / "report.md").read_text()
    assert "whole session" in report and "Wilson" in report and "(survival.png)" in report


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


def test_a_long_evaluation_goes_on_where_it_stopped(tmp_path: Path) -> None:
    out = tmp_path / "eval"
    first = ease_eval("--policies", "stop", "--episodes", "1", "--frames", "40", "--workers", "1",
                      "--out", str(out), "--json")
    assert first.returncode == 0, first.stderr
    held = (out / "episodes" / "stop--room.jsonl").read_text().splitlines()
    assert len(held) == 1
    # Asked for more into the same folder without --resume: refused, nothing lost.
    refused = ease_eval("--policies", "stop,random", "--episodes", "2", "--frames", "40", "--out", str(out))
    assert refused.returncode == 2 and "already holds 1 of these 4 episodes" in refused.stderr
    assert "--resume" in refused.stderr and "Traceback" not in refused.stderr
    resumed = ease_eval("--policies", "stop,random", "--episodes", "2", "--frames", "40", "--workers", "2",
                        "--out", str(out), "--resume", "--json")
    assert resumed.returncode == 0, resumed.stderr
    stop = (out / "episodes" / "stop--room.jsonl").read_text().splitlines()
    assert stop[0] == held[0] and len(stop) == 2  # the first episode was kept, not run again
    results = json.loads((out / "results.json").read_text())
    assert results["config"]["resumed_episodes"] == 1
    details = results["details"]
    assert details["stop"]["room"]["episodes"] == details["random"]["room"]["episodes"] == 2
    first_ar = json.loads(first.stdout.splitlines()[-1])["policies"]["stop"]["room"]["session"]["AR"]["mean"]
    assert details["stop"]["room"]["per_episode"][0]["session"]["AR"] == pytest.approx(first_ar, abs=1e-3)
    assert "held from earlier sittings" in (out / "report.md").read_text()


def test_episodes_of_a_replaced_checkpoint_run_again_with_the_new_one(tmp_path: Path,
                                                                     small_checkpoint: Path) -> None:
    """A learned policy's record names its checkpoint by digest (the focus-steered one's with its
    focus measurement): resumed with another checkpoint for the same policy, the store's episodes
    are not taken for the new model's; they run again."""
    out, other = tmp_path / "eval", tmp_path / "other.pt"
    payload = torch.load(small_checkpoint, weights_only=True)
    payload["info"] = {"variant": "ease", "retrained": True}  # another file, another digest
    torch.save(payload, other)
    args = ("--policies", "ease_focus_pid,stop", "--episodes", "1", "--frames", "30", "--workers", "1",
            "--out", str(out), "--resume", "--json")
    first = ease_eval(*args, "--checkpoint", f"ease={small_checkpoint}")
    assert first.returncode == 0, first.stderr
    focus_file = out / "episodes" / "ease_focus_pid--room.jsonl"
    [record] = [json.loads(line) for line in focus_file.read_text().splitlines()]
    assert record["checkpoint"] == policy_model("ease_focus_pid", {"ease": small_checkpoint})
    assert record["checkpoint"].startswith(model_identity(small_checkpoint))
    assert "checkpoint" not in json.loads((out / "episodes" / "stop--room.jsonl").read_text())
    again = ease_eval(*args, "--checkpoint", f"ease={small_checkpoint}")
    assert "another checkpoint" not in again.stderr  # the same one: held
    assert json.loads((out / "results.json").read_text())["config"]["resumed_episodes"] == 2
    replaced = ease_eval(*args, "--checkpoint", f"ease={other}")
    assert replaced.returncode == 0, replaced.stderr
    assert "1 episode(s)" in replaced.stderr and "another checkpoint" in replaced.stderr
    lines = focus_file.read_text().splitlines()
    assert [json.loads(line)["checkpoint"] for line in lines] == [
        policy_model("ease_focus_pid", {"ease": path}) for path in (small_checkpoint, other)]
    assert json.loads((out / "results.json").read_text())["config"]["resumed_episodes"] == 1  # stop only


def test_eval_scores_a_scenario_file_and_names_a_bad_key(tmp_path: Path) -> None:
    mine = tmp_path / "corridor.toml"
    mine.write_text('name = "corridor"\ndescription = "a long room"\nroom = [12.0, 4.0]\n'
                    "distractors = 1\ncrossing_distractors = 1\n")
    out = tmp_path / "eval"
    result = ease_eval("--policies", "stop", "--scenario-file", str(mine), "--episodes", "1",
                       "--frames", "30", "--workers", "1", "--out", str(out), "--json")
    assert result.returncode == 0, result.stderr
    assert set(json.loads(result.stdout.splitlines()[-1])["policies"]["stop"]) == {"corridor"}
    assert (out / "episodes" / "stop--corridor.jsonl").is_file()
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\ndescription = "x"\ncrossing_distractors = 2\n')
    refused = ease_eval("--scenario-file", str(bad), "--out", str(tmp_path / "b"))
    assert refused.returncode == 2 and str(bad) in refused.stderr and "crossing_distractors" in refused.stderr
    clash = tmp_path / "room.toml"
    clash.write_text('name = "room"\ndescription = "mine"\n')
    refused = ease_eval("--scenario-file", str(clash), "--out", str(tmp_path / "c"))
    assert refused.returncode == 2 and "built-in scenario has that name" in refused.stderr
    assert "Traceback" not in refused.stderr


@pytest.mark.timeout(300)
def test_ctrl_c_stops_a_long_evaluation_at_once_and_keeps_the_finished_episodes(tmp_path: Path) -> None:
    """Ctrl-C (SIGINT to the terminal's process group: `ease eval` and its workers) mid-table: it
    ends in seconds, not after the running episodes, with a sentence and no traceback, no worker
    left behind, and the episodes finished so far kept for --resume."""
    out = tmp_path / "eval"
    evaluation = subprocess.Popen([EASE, "eval", "--no-progress", "--policies", "stop", "--episodes", "12",
                                   "--frames", "300", "--workers", "2", "--out", str(out)],
                                  stderr=subprocess.PIPE, text=True, start_new_session=True)
    stored = out / "episodes" / "stop--room.jsonl"
    assert wait_for(lambda: stored.is_file() and stored.read_text().count("\n") >= 1, 240)
    workers = children_of(evaluation.pid)  # the two workers and multiprocessing's resource tracker
    assert len(workers) >= 2
    os.killpg(evaluation.pid, signal.SIGINT)
    _, stderr = evaluation.communicate(timeout=30)
    assert evaluation.returncode == 130, stderr
    assert "interrupted;" in stderr and "--resume" in stderr and "Traceback" not in stderr, stderr
    kept = int(re.search(r"(\d+) of 12 episodes kept", stderr).group(1))
    assert 1 <= kept < 12 and stored.read_text().count("\n") == kept
    assert wait_for(lambda: not any(alive(pid) for pid in workers), 10)


@pytest.mark.timeout(120)
def test_ctrl_c_while_the_workers_still_start_ends_with_the_sentence_alone(tmp_path: Path) -> None:
    """Ctrl-C in the seconds the spawned workers import torch and the project, before any code of
    theirs runs: the same sentence and no worker's traceback over it (CI once saw one). The signal
    reaches the workers first here, as it can when the parent is slow to end them."""
    out = tmp_path / "eval"
    evaluation = subprocess.Popen([EASE, "eval", "--no-progress", "--policies", "stop", "--episodes", "4",
                                   "--frames", "300", "--workers", "2", "--out", str(out)],
                                  stderr=subprocess.PIPE, text=True, start_new_session=True)
    assert wait_for(lambda: len(children_of(evaluation.pid)) >= 2, 60, poll=0.005)
    time.sleep(0.5)  # past the new Pythons' own start (a SIGINT there kills silently), into the imports
    workers = children_of(evaluation.pid)
    for worker in workers:
        os.kill(worker, signal.SIGINT)
    time.sleep(1.0)
    os.killpg(evaluation.pid, signal.SIGINT)
    _, stderr = evaluation.communicate(timeout=30)
    assert evaluation.returncode == 130, stderr
    assert "interrupted; 0 of 4 episodes kept" in stderr and "Traceback" not in stderr, stderr
    assert wait_for(lambda: not any(alive(pid) for pid in workers), 10)
