"""Sequence replay never mixes episodes; the DQN update follows the TD target; epsilon decays."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ease_agent.control.dqn import DqnConfig, DqnLearner, epsilon, n_step_targets
from ease_agent.control.replay_buffer import NO_ACTION, SequenceReplay

# Learns, trains or compares learned behaviour: the suite runs it again under other CPU kernels.
pytestmark = pytest.mark.learning

SHAPE = (320, 7, 7)


def fill(replay: SequenceReplay, episodes: list[int]) -> None:
    """Episodes of the given lengths (actions), each followed by its final observation."""
    alpha = torch.full((7, 7), 1 / 49)
    for episode, length in enumerate(episodes):
        features = torch.full(SHAPE, float(episode))
        for step in range(length):
            replay.add(features, alpha, step % 7, float(step), step == length - 1, episode)
        replay.add(features, alpha, NO_ACTION, 0.0, False, episode)


def test_windows_stay_inside_one_episode_and_in_order() -> None:
    replay = SequenceReplay(capacity=100)
    fill(replay, [5, 12, 3, 20])
    batch = replay.sample(64, 6, np.random.default_rng(0))
    assert batch.features.shape == (6, 64, *SHAPE) and batch.features.dtype == torch.float32
    episodes = batch.features[:, :, 0, 0, 0]
    assert torch.all(episodes == episodes[0])  # one episode per window
    assert 2.0 not in episodes[0].tolist()  # 3 steps + its final observation: too short for 6
    rewards = batch.rewards
    inside = batch.actions[:-1] != NO_ACTION
    assert torch.all(inside)  # only the last entry of a window may be a final observation
    assert torch.all((rewards[1:-1] - rewards[:-2] == 1) | batch.terminal[:-2])


def test_the_ring_overwrites_the_oldest_and_never_samples_across_the_write_head() -> None:
    replay = SequenceReplay(capacity=16)
    fill(replay, [10, 10, 10])  # 33 entries into 16 slots
    assert len(replay) == 16
    for _ in range(20):
        batch = replay.sample(8, 5, np.random.default_rng())
        episodes = batch.features[:, :, 0, 0, 0]
        assert torch.all(episodes == episodes[0]) and set(episodes[0].tolist()) <= {1.0, 2.0}
    with pytest.raises(ValueError, match="no stored episode has 30"):
        replay.sample(1, 30, np.random.default_rng())


def test_two_interleaved_streams_give_windows_of_one_episode_each() -> None:
    """Two training environments add their steps in turn; each writes a ring of its own, so a
    window is never a mixture (one ring would hold A, B, A, B, ... and pass the ends' check)."""
    replay = SequenceReplay(capacity=40, streams=2)
    alpha = torch.full((7, 7), 1 / 49)
    for step in range(30):  # 30 steps each: both rings (20 entries) wrap
        for stream, episode in ((0, 7), (1, 8)):
            features = torch.full(SHAPE, float(episode))
            replay.add(features, alpha, step % 7, float(step), False, episode, stream)
    assert len(replay) == 40
    seen = set()
    for seed in range(10):
        batch = replay.sample(16, 6, np.random.default_rng(seed))
        episodes = batch.features[:, :, 0, 0, 0]
        assert torch.all(episodes == episodes[0])
        assert torch.all(batch.rewards[1:] - batch.rewards[:-1] == 1)  # consecutive steps
        assert torch.all(batch.rewards >= 10)  # the oldest 10 of each stream were overwritten
        seen |= set(episodes[0].tolist())
    assert seen == {7.0, 8.0}
    with pytest.raises(ValueError, match="two entries per stream"):
        SequenceReplay(capacity=3, streams=2)


def test_epsilon_is_random_in_stage_one_then_decays_to_its_floor() -> None:
    config = DqnConfig(epsilon_decay_steps=1000)
    assert epsilon(config, -5) == 1.0 == epsilon(config, 0)
    assert epsilon(config, 500) == pytest.approx(0.51)
    assert epsilon(config, 1000) == pytest.approx(0.02) == epsilon(config, 10**6)


@pytest.mark.timeout(300)
def test_td_updates_fit_the_bootstrapped_target() -> None:
    """A one-state, always-rewarded task: Q of the taken action converges towards r / (1 - gamma)."""
    config = DqnConfig(hidden=32, replay_capacity=2000, batch=16, learning_rate=3e-3, gamma=0.5, burn_in=1,
                       unroll=3, target_sync_every=20)
    learner = DqnLearner(config)
    features, alpha = torch.zeros(SHAPE), torch.full((7, 7), 1 / 49)
    for _ in range(400):
        learner.replay.add(features, alpha, 2, 1.0, False, 0)
    assert learner.ready()
    losses = [learner.update().loss for _ in range(300)]
    q, _ = learner.online(features[None, None], alpha[None, None])
    assert q[0, 0, 2].item() == pytest.approx(2.0, abs=0.25)  # 1 / (1 - 0.5)
    assert np.mean(losses[-20:]) < np.mean(losses[:20])
    assert learner.updates == 300
    # The target network follows the online one only at sync points.
    assert all(torch.equal(a, b) for a, b in zip(learner.online.state_dict().values(),
                                                 learner.target.state_dict().values(), strict=True))


def test_an_optimiser_state_saved_without_the_fused_kernel_loads_into_a_fused_one() -> None:
    """Older checkpoints hold plain Adam's state; loading it must keep the fused kernel (torch's
    load_state_dict would take the file's option) and go on stepping exactly as plain Adam."""
    import copy

    from ease_agent.optim import adam, load_optimiser_state

    torch.manual_seed(0)
    plain_model, fused_model = torch.nn.Linear(4, 2), torch.nn.Linear(4, 2)
    fused_model.load_state_dict(plain_model.state_dict())
    plain = torch.optim.Adam(plain_model.parameters(), lr=1e-2)
    data = torch.randn(8, 4)
    for _ in range(3):
        plain.zero_grad()
        plain_model(data).square().sum().backward()
        plain.step()
    fused_model.load_state_dict(plain_model.state_dict())
    fused = adam(fused_model.parameters(), 1e-2)
    load_optimiser_state(fused, copy.deepcopy(plain.state_dict()))  # as from a file: no shared tensors
    assert all(group["fused"] for group in fused.param_groups)
    for optimiser, model in ((plain, plain_model), (fused, fused_model)):
        optimiser.zero_grad()
        model(data).square().sum().backward()
        optimiser.step()
    for a, b in zip(plain_model.parameters(), fused_model.parameters(), strict=True):
        assert torch.allclose(a, b, atol=1e-6)


def test_n_step_targets_sum_rewards_until_the_episode_or_the_window_ends() -> None:
    rewards = torch.tensor([[1.0], [2.0], [3.0]])
    terminal = torch.tensor([[False], [True], [False]])
    bootstrap = torch.tensor([[10.0], [20.0], [30.0]])
    one = n_step_targets(rewards, terminal, bootstrap, 0.5, 1)
    assert one.flatten().tolist() == [1 + 0.5 * 10, 2.0, 3 + 0.5 * 30]  # the episode ends after step 1
    two = n_step_targets(rewards, terminal, bootstrap, 0.5, 2)
    assert two.flatten().tolist() == [1 + 0.5 * 2, 2.0, 3 + 0.5 * 30]  # no bootstrap past the end
    alive = torch.zeros_like(terminal)
    three = n_step_targets(rewards, alive, bootstrap, 0.5, 3)
    assert three.flatten().tolist() == [1 + 0.5 * 2 + 0.25 * 3 + 0.125 * 30, 2 + 0.5 * 3 + 0.25 * 30,
                                        3 + 0.5 * 30]  # fewer rewards near the window's end
    generator = torch.Generator().manual_seed(0)
    r, b = torch.randn(5, 4, generator=generator), torch.randn(5, 4, generator=generator)
    done = torch.rand(5, 4, generator=generator) < 0.3
    assert torch.allclose(n_step_targets(r, done, b, 0.9, 1), r + 0.9 * b * (~done).float())
    with pytest.raises(ValueError, match="n_step must be 1 to unroll"):
        DqnConfig(unroll=4, n_step=5)
