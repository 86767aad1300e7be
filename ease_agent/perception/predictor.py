"""LSTM-Event: predicts the next feature map from the current one, trained online.

The default is the method's closest ancestor's design (Aakur & Sarkar): one LSTM with shared
weights applied at every one of the 7 x 7 grid cells (the cells are the batch), reading the
cell's 320 features and predicting the cell's next 320 (or, `residual`, their change). Each
frame it is trained on the error of the prediction it made one frame earlier (truncated
back-propagation over one step), with its own optimiser; the hidden state carries on, detached.
"""

from __future__ import annotations

import copy
import threading
from dataclasses import dataclass
from pathlib import Path

import torch

from ease_agent.optim import adam, load_optimiser_state

#: One training example: (input features, the LSTM state before it, the features that followed).
Example = tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor] | None, torch.Tensor]


@dataclass(frozen=True)
class PredictorConfig:
    channels: int = 320
    hidden: int = 320
    learning_rate: float = 1e-4
    seed: int = 0
    #: Predict the change instead of the next map: the read-out is added to the current features
    #: and starts at zero, so before it has learnt anything the prediction is "no change" and the
    #: error is where the features changed. (Off: the read-out predicts the map itself from a
    #: random start, and its error is its own noise until it has learnt; on Lite0's stride-16
    #: stage that took over a thousand frames, `benchmarks/measure_lite0_focus_steering.py`.)
    residual: bool = False


class CellLSTM(torch.nn.Module):
    """One LSTM cell shared by every grid location, plus a linear read-out."""

    def __init__(self, channels: int, hidden: int, residual: bool = False) -> None:
        super().__init__()
        self.cell = torch.nn.LSTMCell(channels, hidden)
        self.readout = torch.nn.Linear(hidden, channels)
        self.residual = residual
        if residual:
            torch.nn.init.zeros_(self.readout.weight)
            torch.nn.init.zeros_(self.readout.bias)

    def forward(self, features: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor] | None):  # type: ignore[no-untyped-def]
        """features: C x H x W -> (prediction C x H x W, new state)."""
        channels, height, width = features.shape
        cells = features.reshape(channels, height * width).T  # (H*W) x C: the cells are the batch
        h, c = self.cell(cells, state)
        prediction = self.readout(h).T.reshape(channels, height, width)
        return (features + prediction if self.residual else prediction), (h, c)


@dataclass(frozen=True)
class PredictionStep:
    """The error of the last prediction against the frame that arrived, per cell and in total."""

    cell_error: torch.Tensor  # H x W, squared error summed over channels
    total_error: float  # L_E = ||f_t - f^_t||^2


class EventPredictor:
    def __init__(self, config: PredictorConfig | None = None) -> None:
        self.config = config or PredictorConfig()
        torch.manual_seed(self.config.seed)
        self.model = CellLSTM(self.config.channels, self.config.hidden, self.config.residual)
        self.optimiser = adam(self.model.parameters(), self.config.learning_rate)
        self._state: tuple[torch.Tensor, torch.Tensor] | None = None
        self._pending: tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor] | None] | None = None
        self.updates = 0
        #: Held while the model is in use, so an off-path learner can swap weights in safely.
        self.lock = threading.Lock()
        #: The latest (input, LSTM state, target) training example, for an off-path learner.
        self.last_example: Example | None = None

    def step(self, features: torch.Tensor, learn: bool = True) -> PredictionStep | None:
        """Score the previous prediction against `features` (C x H x W), learn from it, and
        predict the next frame. None for the very first frame (nothing was predicted yet)."""
        features = features.detach().clone()  # the encoder's output is an inference-mode tensor
        result = None
        if self._pending is not None:
            previous, state = self._pending
            with self.lock, torch.set_grad_enabled(learn):
                prediction, new_state = self.model(previous, state)
                squared = (prediction - features) ** 2
                loss = squared.sum()
                if learn:
                    self.optimiser.zero_grad(set_to_none=True)
                    loss.backward()
                    self.optimiser.step()
                    self.updates += 1
            self._state = (new_state[0].detach(), new_state[1].detach())
            self.last_example = (previous, state, features)
            result = PredictionStep(squared.detach().sum(dim=0), float(loss.detach()))
        self._pending = (features, self._state)
        return result

    def stream(self) -> EventPredictor:
        """A predictor for another stream of frames (a second training environment): the same
        model, optimiser and lock, so both learn into one set of weights, with a recurrent state
        and update count of its own."""
        other = copy.copy(self)
        other.updates = 0
        other.reset()
        return other

    def reset(self) -> None:
        """Forget the sequence (a new episode), keep what was learnt."""
        self._state = None
        self._pending = None
        self.last_example = None

    def save(self, path: Path) -> None:
        torch.save({"model": self.model.state_dict(), "optimiser": self.optimiser.state_dict(),
                    "updates": self.updates, "config": self.config.__dict__}, path)

    def load(self, path: Path) -> None:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
        self.model.load_state_dict(checkpoint["model"])
        load_optimiser_state(self.optimiser, checkpoint["optimiser"])
        self.updates = int(checkpoint["updates"])
