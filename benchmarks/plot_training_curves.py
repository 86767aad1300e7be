"""Several training runs' curves in one figure: each finished episode's AR and AL against the
step it ended at, with a moving mean over 10 episodes (`ease_agent/training/curve.py`). A run is
its `ease train --out` folder: its `curve.csv`, or for a run saved before the trainer wrote
one, the scores in its `resume.pt` (their steps estimated from the episodes' lengths).

    .venv/bin/python benchmarks/plot_training_curves.py runs/ab/A0 runs/ab/B0 --names A0,B0 \\
        --out docs/results/training_curves.png [--title TEXT]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from ease_agent.training import curve


def episodes_of_run(folder: Path) -> list[curve.Episode]:
    """A run folder's finished episodes: its curve.csv, or an older run's resume.pt."""
    if (folder / "curve.csv").is_file():
        return curve.read_csv(folder / "curve.csv")
    if (folder / "resume.pt").is_file():
        state = torch.load(folder / "resume.pt", map_location="cpu", weights_only=False)
        return curve.with_steps(state["progress"]["episode_scores"])
    raise SystemExit(f"{folder}: neither curve.csv nor resume.pt; is it an `ease train --out` folder?")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--names", help="comma-separated, one per run (default: the folders' names)")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--title", default="")
    args = parser.parse_args()
    names = args.names.split(",") if args.names else [run.name for run in args.runs]
    if len(names) != len(args.runs):
        raise SystemExit(f"{len(names)} names for {len(args.runs)} runs")
    curve.plot({name: episodes_of_run(run) for name, run in zip(names, args.runs, strict=True)}, args.out,
               title=args.title)
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
