"""The training curve: each finished episode's AR, AL and step, as numbers and drawn."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import torch

from ease_agent.training import curve

ROOT = Path(__file__).parents[2]


def test_the_moving_mean_is_over_what_there_is_at_first_then_the_window() -> None:
    np.testing.assert_allclose(curve.moving_mean([2, 4, 6, 8], window=2), [2, 3, 5, 7])
    np.testing.assert_allclose(curve.moving_mean([1, 2, 3], window=10), [1, 1.5, 2])


def test_scores_without_steps_get_the_frames_of_the_episodes_finished_so_far() -> None:
    assert curve.with_steps([(10.0, 200), (-5.0, 150)]) == [(10.0, 200, 200), (-5.0, 150, 350)]
    assert curve.with_steps([[1.5, 30, 64]]) == [(1.5, 30, 64)]  # as resume.pt holds them


def test_the_curve_reads_back_and_draws_each_run(tmp_path: Path) -> None:
    rising = [(float(k), 100 + k, 200 * (k + 1)) for k in range(30)]
    curve.write_csv(rising, tmp_path / "curve.csv")
    assert curve.read_csv(tmp_path / "curve.csv") == rising
    curve.plot({"rising": rising, "flat": [(0.0, 100, 200 * (k + 1)) for k in range(30)]}, tmp_path / "c.png")
    image = cv2.imread(str(tmp_path / "c.png"))
    assert image is not None and image.shape[0] > 300
    # matplotlib's first two colours, C0 (blue) and C1 (orange), each drawn.
    for bgr in ((180, 119, 31), (14, 127, 255)):
        assert (np.abs(image.astype(int) - bgr).sum(axis=2) < 40).sum() > 50


def test_the_figure_of_several_runs_reads_their_folders(tmp_path: Path) -> None:
    new, old = tmp_path / "new", tmp_path / "old"
    new.mkdir()
    old.mkdir()
    curve.write_csv([(5.0, 200, 200), (9.0, 200, 400)], new / "curve.csv")
    # A run saved before the trainer recorded steps: (AR, AL) pairs in its resume.pt.
    torch.save({"progress": {"episode_scores": [[1.0, 200], [2.0, 120]]}}, old / "resume.pt")
    out = tmp_path / "both.png"
    script = str(ROOT / "benchmarks" / "plot_training_curves.py")
    done = subprocess.run([sys.executable, script, str(new), str(old), "--names", "a,b", "--out", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert cv2.imread(str(out)) is not None
    empty = subprocess.run([sys.executable, script, str(tmp_path), "--out", str(out)], capture_output=True,
                           text=True)
    assert empty.returncode != 0 and "neither curve.csv nor resume.pt" in empty.stderr
