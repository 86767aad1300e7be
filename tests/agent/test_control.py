"""The Q-network's shapes, recurrence and learning signal; the three rewards."""

from __future__ import annotations

import math

import pytest
import torch

from ease_agent.control.q_network import LstmQNetwork
from ease_agent.control.reward import intrinsic_reward, reward


def test_q_values_for_a_sequence_and_a_carried_state() -> None:
    torch.manual_seed(0)
    network = LstmQNetwork()
    features = torch.randn(4, 2, 320, 7, 7)
    alpha = torch.softmax(torch.randn(4, 2, 49), -1).reshape(4, 2, 7, 7)
    q, (h, c) = network(features, alpha)
    assert q.shape == (4, 2, 7) and h.shape == (1, 2, 1024)
    # Step by step with the carried state gives the same values as the whole sequence at once.
    state, stepwise = None, []
    for t in range(4):
        q_t, state = network(features[t:t + 1], alpha[t:t + 1], state)
        stepwise.append(q_t)
    assert torch.allclose(torch.cat(stepwise), q, atol=1e-5)
    assert 10e6 < sum(p.numel() for p in network.parameters()) < 12e6


def test_the_td_loss_reaches_every_layer() -> None:
    network = LstmQNetwork()
    q, _ = network(torch.randn(2, 3, 320, 7, 7), torch.full((2, 3, 7, 7), 1 / 49))
    torch.nn.functional.smooth_l1_loss(q[:, :, 0], torch.ones(2, 3)).backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in network.parameters())


def test_alpha_changes_the_q_values() -> None:
    torch.manual_seed(1)
    network = LstmQNetwork()
    features = torch.randn(1, 1, 320, 7, 7)
    left, right = torch.zeros(1, 1, 7, 7), torch.zeros(1, 1, 7, 7)
    left[..., 3, 0], right[..., 3, 6] = 1.0, 1.0
    assert not torch.allclose(network(features, left)[0], network(features, right)[0])


def test_rewards() -> None:
    assert intrinsic_reward((112, 112), 224, 224) == 0.0
    assert intrinsic_reward((0, 0), 224, 224) == pytest.approx(-math.sqrt(0.5))
    assert reward("ease", (168, 112), 224, 224) == pytest.approx(-0.25)
    assert reward("supervised", (0, 0), 224, 224, tracking_reward=0.8) == 0.8
    assert reward("hybrid", (168, 112), 224, 224, tracking_reward=0.8) == pytest.approx(0.55)
    with pytest.raises(ValueError, match="needs the twin's tracking reward"):
        reward("hybrid", (0, 0), 224, 224)
    with pytest.raises(ValueError, match="unknown variant"):
        reward("greedy", (0, 0), 224, 224)
