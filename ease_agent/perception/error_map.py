"""Spatial uncertainty from the prediction error: alpha = softmax over the grid of error / tau,
its argmax cell u_t and where that cell lies in the image."""

from __future__ import annotations

from dataclasses import dataclass

import torch

#: Default temperature. The per-cell errors are normalised by their mean first, so tau is a
#: scale-free contrast: at 1.0, a cell with twice the mean error gets e times the weight of an
#: average cell. (Measured in the twin: see docs/perception.md.)
DEFAULT_TAU = 1.0


@dataclass(frozen=True)
class Attention:
    alpha: torch.Tensor  # H x W, sums to 1
    cell: tuple[int, int]  # (row, column) of the argmax: u_t
    point: tuple[float, float]  # u_t in image pixels (x, y), the cell's centre


def attention(cell_error: torch.Tensor, width: int, height: int, tau: float = DEFAULT_TAU) -> Attention:
    if tau <= 0:
        raise ValueError(f"tau must be positive, got {tau}")
    rows, cols = cell_error.shape
    scaled = cell_error / (cell_error.mean() + 1e-12) / tau
    alpha = torch.softmax(scaled.flatten(), dim=0).reshape(rows, cols)
    index = int(torch.argmax(alpha))
    row, col = divmod(index, cols)
    return Attention(alpha, (row, col), ((col + 0.5) * width / cols, (row + 0.5) * height / rows))
