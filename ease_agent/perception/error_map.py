"""Spatial uncertainty from the prediction error: alpha = softmax over the grid of error / tau,
its argmax cell u_t and where that cell lies in the image."""

from __future__ import annotations

from dataclasses import dataclass

import torch

#: Default temperature. The per-cell errors are divided by their mean first, so tau is a
#: scale-free contrast. Chosen by `benchmarks/measure_tau.py` in the twin: at 0.25, 73 % of the
#: attention falls on a moving person who covers 28 % of the grid, while alpha still spreads over
#: about 8 cells (entropy 2.1 of 3.9); at 1.0 it is nearly uniform (44 %, 3.7), at 0.1 nearly
#: one-hot (83 %, 0.9). See docs/perception.md.
DEFAULT_TAU = 0.25


@dataclass(frozen=True)
class Attention:
    alpha: torch.Tensor  # H x W, sums to 1
    cell: tuple[int, int]  # (row, column) of the argmax: u_t
    point: tuple[float, float]  # u_t in image pixels (x, y), the cell's centre


def cell_centre(row: int, col: int, rows: int, cols: int, width: int, height: int) -> tuple[float, float]:
    """Where cell (row, col) of a rows x cols grid over a width x height image lies: its centre in
    pixels (x, y)."""
    return (col + 0.5) * width / cols, (row + 0.5) * height / rows


def attention(cell_error: torch.Tensor, width: int, height: int, tau: float = DEFAULT_TAU) -> Attention:
    if tau <= 0:
        raise ValueError(f"tau must be positive, got {tau}")
    rows, cols = cell_error.shape
    scaled = cell_error / (cell_error.mean() + 1e-12) / tau
    alpha = torch.softmax(scaled.flatten(), dim=0).reshape(rows, cols)
    index = int(torch.argmax(alpha))
    row, col = divmod(index, cols)
    return Attention(alpha, (row, col), cell_centre(row, col, rows, cols, width, height))


def without_bands(cell_error: torch.Tensor) -> torch.Tensor:
    """The error map less each row's median, floored at zero: what stands out within its own row.
    A change that spans the whole width raises a row everywhere and is taken out: the base
    pitches when it starts or stops (the camera tips, every horizontal edge of a wall or a desk
    moves a row) and advancing moves them too; a person, a few cells wide, stays. Measured in
    the twin's office, where the focus left a person for such bands: `docs/control.md`, "The
    focus measurement"."""
    return (cell_error - cell_error.median(dim=1, keepdim=True).values).clamp(min=0.0)
