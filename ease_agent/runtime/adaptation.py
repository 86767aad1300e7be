"""Online adaptation of the LSTM-Event predictor while the agent runs, off the frame path.

The live predictor only predicts (no gradients on the frame path). Its training examples go to
a shadow copy trained in a worker thread with its own optimiser; every `sync_every` updates the
shadow's weights are copied into the live model under the predictor's lock (about a millisecond).
Off by default on the robot: a model that drifts in the field is harder to reason about."""

from __future__ import annotations

import copy

import torch

from ease_agent.optim import adam
from ease_agent.perception.predictor import EventPredictor, Example
from ease_agent.runtime.offpath import OffPathWorker


class OnlineAdaptation:
    def __init__(self, predictor: EventPredictor, sync_every: int = 30, capacity: int = 8) -> None:
        self.live, self.sync_every = predictor, sync_every
        self.shadow = copy.deepcopy(predictor.model)
        self.optimiser = adam(self.shadow.parameters(), predictor.config.learning_rate)
        self.updates = self.syncs = 0
        self.worker: OffPathWorker[Example] = OffPathWorker("predictor-adaptation", self._learn, capacity)

    def offer(self) -> None:
        """Queue the live predictor's latest example (call after each perception step)."""
        if self.live.last_example is not None:
            self.worker.submit(self.live.last_example)

    def _learn(self, example: Example) -> None:
        previous, state, target = example
        prediction, _ = self.shadow(previous, state)
        loss = ((prediction - target) ** 2).sum()
        self.optimiser.zero_grad(set_to_none=True)
        loss.backward()
        self.optimiser.step()
        self.updates += 1
        if self.updates % self.sync_every == 0:
            with self.live.lock, torch.no_grad():
                self.live.model.load_state_dict(self.shadow.state_dict())
            self.syncs += 1

    def close(self) -> None:
        self.worker.close()
