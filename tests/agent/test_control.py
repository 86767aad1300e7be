"""The Q-network's shapes, recurrence and learning signal; the three rewards."""

from __future__ import annotations

import math

import pytest
import torch

from ease_agent.control.q_network import LstmQNetwork
from ease_agent.control.reward import intrinsic_reward, reward

# Learns, trains or compares learned behaviour: the suite runs it again under other CPU kernels.
pytestmark = pytest.mark.learning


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


def test_the_intrinsic_reward_peaks_when_the_uncertainty_peak_is_centred() -> None:
    from ease_agent.perception.error_map import attention

    rewards = {}
    for row in range(7):
        for col in range(7):
            errors = torch.ones(7, 7)
            errors[row, col] = 50.0  # the uncertainty peak in this cell
            rewards[(row, col)] = intrinsic_reward(attention(errors, 224, 224).point, 224, 224)
    assert max(rewards, key=rewards.get) == (3, 3) and rewards[(3, 3)] == 0.0
    assert rewards[(3, 2)] == rewards[(3, 4)] == rewards[(2, 3)] > rewards[(3, 1)] > rewards[(0, 0)]


def test_hybrid_and_supervised_rewards_take_the_twins_tracking_reward(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from ease_agent.control.dqn import DqnConfig
    from ease_agent.training.trainer import TrainConfig, Trainer

    seen: dict[str, list[dict[str, float]]] = {}
    for variant in ("hybrid", "supervised"):
        trainer = Trainer(TrainConfig(variant=variant, steps=6, stage_one_steps=6, calibration_frames=0,
                                      checkpoint_every=10**9, dqn=DqnConfig(hidden=16, replay_capacity=64),
                                      environments=1, environment_processes=False),
                          tmp_path / variant)
        try:
            trainer.run(lambda progress, metrics, v=variant: seen.setdefault(v, []).append(dict(metrics)))
        finally:
            trainer.close()
    for metrics in seen["supervised"]:
        assert metrics["reward"] == metrics["tracking"]
    for metrics in seen["hybrid"]:
        intrinsic = intrinsic_reward((metrics["focus_x"], metrics["focus_y"]), 224, 224)
        assert metrics["reward"] == pytest.approx(intrinsic + metrics["tracking"])
    assert any(m["tracking"] != 0 for m in seen["hybrid"])
