"""The Q-network of the paper: state {f_t, alpha}; an LSTM ("LSTM-QVal") aggregates it into a
1024-d vector; FC 256, FC 64, one Q value per motion primitive.

The 320 x 7 x 7 features are first reduced to 32 channels by a 1 x 1 convolution and alpha is
appended as a 33rd channel, so the LSTM reads 33 x 49 = 1617 numbers a step instead of 15,729
(which would need a 68 M-parameter LSTM; this one has 11 M). The encoder is perception's, shared.
"""

from __future__ import annotations

import torch

FEATURES, GRID = 320, 7
REDUCED = 32


class LstmQNetwork(torch.nn.Module):
    def __init__(self, actions: int = 7, hidden: int = 1024) -> None:
        super().__init__()
        self.reduce = torch.nn.Conv2d(FEATURES, REDUCED, kernel_size=1)
        self.lstm = torch.nn.LSTM((REDUCED + 1) * GRID * GRID, hidden)
        self.head = torch.nn.Sequential(
            torch.nn.Linear(hidden, 256), torch.nn.ReLU(),
            torch.nn.Linear(256, 64), torch.nn.ReLU(),
            torch.nn.Linear(64, actions))

    def forward(self, features: torch.Tensor, alpha: torch.Tensor,
                state: tuple[torch.Tensor, torch.Tensor] | None = None):  # type: ignore[no-untyped-def]
        """features T x B x 320 x 7 x 7, alpha T x B x 7 x 7 -> (Q T x B x actions, LSTM state)."""
        steps, batch = features.shape[:2]
        reduced = torch.relu(self.reduce(features.flatten(0, 1)))
        joined = torch.cat([reduced, alpha.flatten(0, 1).unsqueeze(1)], dim=1)
        aggregated, state = self.lstm(joined.reshape(steps, batch, -1), state)
        return self.head(aggregated), state
