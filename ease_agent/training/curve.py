"""A training run's curve: each finished episode's AR and AL against the step (camera frame)
it ended at, as numbers (`curve.csv`) and drawn with a moving mean (`curve.png`), written into
the run's folder beside `agent.pt` at every checkpoint; and several runs' curves in one figure
(`benchmarks/plot_training_curves.py`), to compare recipes or seeds."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

#: One finished episode: (AR, AL in frames, the run's step when it ended).
Episode = tuple[float, int, int]
#: Episodes in the moving mean the curves are drawn with (the trainer's "recent AR" is over 10).
WINDOW = 10


def with_steps(scores: Sequence[Sequence[float]]) -> list[Episode]:
    """Episode scores as `Progress` holds them. A run saved before the step was recorded holds
    (AR, AL) pairs: their step is estimated as the frames of the episodes finished so far (exact
    for one environment; with several, off by at most the episodes still under way)."""
    episodes: list[Episode] = []
    frames = 0
    for score in scores:
        frames += int(score[1])
        step = int(score[2]) if len(score) > 2 else frames
        episodes.append((float(score[0]), int(score[1]), step))
    return episodes


def moving_mean(values: Sequence[float], window: int = WINDOW) -> np.ndarray:
    """Each value's mean with up to `window - 1` before it (the first ones over what there is)."""
    data = np.asarray(values, dtype=float)
    sums = np.cumsum(np.concatenate([[0.0], data]))
    counts = np.minimum(np.arange(1, len(data) + 1), window)
    ends = np.arange(1, len(data) + 1)
    return (sums[ends] - sums[ends - counts]) / counts


def write_csv(episodes: Sequence[Episode], path: Path) -> None:
    with path.open("w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["step", "episode", "AR", "AL"])
        for index, (ar, al, step) in enumerate(episodes):
            writer.writerow([step, index, f"{ar:.4f}", al])


def read_csv(path: Path) -> list[Episode]:
    with path.open(newline="") as file:
        return [(float(row["AR"]), int(row["AL"]), int(row["step"])) for row in csv.DictReader(file)]


def plot(runs: Mapping[str, Sequence[Episode]], path: Path, title: str = "", window: int = WINDOW) -> None:
    """AR and AL against steps, one line per run (its moving mean over `window` episodes) over
    the episodes themselves, faint."""
    import matplotlib

    matplotlib.use("Agg")  # files only: no display here
    import matplotlib.pyplot as plt

    figure, (ar_axes, al_axes) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for index, (name, episodes) in enumerate(runs.items()):
        if not episodes:
            continue
        colour = f"C{index % 10}"
        steps = [e[2] for e in episodes]
        for axes, column in ((ar_axes, 0), (al_axes, 1)):
            values = [e[column] for e in episodes]
            axes.plot(steps, values, ".", color=colour, alpha=0.25, markersize=3)
            axes.plot(steps, moving_mean(values, window), "-", color=colour, label=name)
    ar_axes.set_ylabel(f"AR per episode (mean of {window})")
    al_axes.set_ylabel(f"AL per episode (mean of {window})")
    al_axes.set_xlabel("step (camera frames)")
    if any(runs.values()):  # a checkpoint before the first episode ends has nothing to label
        ar_axes.legend(loc="best", fontsize="small")
    if title:
        ar_axes.set_title(title)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def write_run_curve(episodes: Sequence[Episode], folder: Path, name: str) -> None:
    """`curve.csv` and `curve.png` in a run's folder."""
    write_csv(episodes, folder / "curve.csv")
    plot({name: episodes}, folder / "curve.png", title=name)
