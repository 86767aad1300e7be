"""Online adaptation: the live predictor only predicts; a shadow copy learns in a worker thread
and its weights reach the live model."""

from __future__ import annotations

import time

import pytest
import torch

from ease_agent.perception.predictor import EventPredictor, PredictorConfig
from ease_agent.runtime.adaptation import OnlineAdaptation
from ease_agent.runtime.offpath import OffPathWorker

# Learns, trains or compares learned behaviour: the suite runs it again under other CPU kernels.
pytestmark = pytest.mark.learning


def test_the_shadow_learns_and_its_weights_reach_the_live_model() -> None:
    predictor = EventPredictor(PredictorConfig(hidden=32, learning_rate=1e-2))
    before = {k: v.clone() for k, v in predictor.model.state_dict().items()}
    adaptation = OnlineAdaptation(predictor, sync_every=5, capacity=64)
    torch.manual_seed(0)
    pattern = [torch.randn(320, 7, 7) for _ in range(3)]
    errors = []
    for i in range(60):
        scored = predictor.step(pattern[i % 3], learn=False)  # the frame path: no gradients
        if scored is not None:
            errors.append(scored.total_error)
        adaptation.offer()
        time.sleep(0.01)
    adaptation.close()
    assert predictor.updates == 0  # nothing learnt on the frame path
    assert adaptation.updates > 20 and adaptation.syncs >= 4
    after = predictor.model.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)
    assert sum(errors[-9:]) < sum(errors[:9])  # the live model predicts the repeating pattern better


def test_a_slow_worker_drops_items_instead_of_blocking() -> None:
    handled = []
    worker = OffPathWorker("slow", lambda item: (time.sleep(0.05), handled.append(item)), capacity=2)
    accepted = [worker.submit(i) for i in range(20)]  # a blocking hand-over would accept all twenty
    assert worker.close(timeout=5)
    assert worker.dropped == accepted.count(False) > 0 and len(handled) == accepted.count(True)
