"""Deep Q-learning for the LSTM-QVal network: the paper's settings (replay 50,000, batch 32,
learning rate 1e-5, gamma 0.99, a target network, epsilon decaying to 0.02, Huber TD loss) with
sequence replay and burn-in for the recurrent state (see `replay.py` for why)."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch

from ease_agent.control.q_network import LstmQNetwork
from ease_agent.control.replay_buffer import SequenceReplay
from ease_agent.optim import adam, load_optimiser_state

LstmState = tuple[torch.Tensor, torch.Tensor]


@dataclass(frozen=True)
class DqnConfig:
    actions: int = 7
    hidden: int = 1024  # LSTM-QVal's aggregate, as in the paper
    replay_capacity: int = 50_000
    batch: int = 32
    learning_rate: float = 1e-5
    gamma: float = 0.99
    burn_in: int = 4
    unroll: int = 8
    target_sync_every: int = 1_000  # learner updates between target-network copies
    epsilon_start: float = 1.0
    epsilon_end: float = 0.02
    epsilon_decay_steps: int = 100_000  # camera frames of decay, counted from the TD stage
    gradient_clip: float = 10.0
    #: Rewards summed before bootstrapping (1: the paper's one-step target; at most `unroll`).
    #: A longer sum carries a small per-step advantage (a turn that gains a degree) through a
    #: few steps at once instead of one target-network sync at a time.
    n_step: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        if not 1 <= self.n_step <= self.unroll:
            raise ValueError(f"n_step must be 1 to unroll ({self.unroll}), not {self.n_step}")

    @property
    def sequence(self) -> int:
        return self.burn_in + self.unroll + 1


def epsilon(config: DqnConfig, steps_into_td: int) -> float:
    """Linear decay from `epsilon_start` to `epsilon_end`; fully random before the TD stage."""
    if steps_into_td <= 0:
        return 1.0
    fraction = min(1.0, steps_into_td / max(1, config.epsilon_decay_steps))
    return config.epsilon_start + fraction * (config.epsilon_end - config.epsilon_start)


def n_step_targets(rewards: torch.Tensor, terminal: torch.Tensor, bootstrap: torch.Tensor, gamma: float,
                   n: int) -> torch.Tensor:
    """TD targets (T x B) for each step of a window: up to `n` rewards from it on, then the
    bootstrap value of the state reached (`bootstrap[t]`: max target Q after step t). Near the
    window's end fewer rewards are summed; an episode's end stops both the sum and the bootstrap.
    With n = 1 this is r_t + gamma * (not terminal_t) * bootstrap_t, computed as one expression:
    the paper's default stays off the per-step loop on the learner's every update."""
    if n == 1:
        return rewards + gamma * bootstrap * (~terminal).float()
    steps = rewards.shape[0]
    targets = torch.empty_like(rewards)
    for t in range(steps):
        total = torch.zeros_like(rewards[t])
        alive = torch.ones_like(rewards[t])
        discount = 1.0
        last = min(t + n, steps) - 1
        for k in range(t, last + 1):
            total = total + alive * discount * rewards[k]
            alive = alive * (~terminal[k]).float()
            discount *= gamma
        targets[t] = total + alive * discount * bootstrap[last]
    return targets


class QPolicy:
    """Acting: greedy (or epsilon-greedy) on the Q-network, carrying the LSTM state from frame
    to frame within an episode."""

    def __init__(self, network: LstmQNetwork, rng: np.random.Generator) -> None:
        self.network, self.rng = network, rng
        self.state: LstmState | None = None
        self.last_q: torch.Tensor | None = None

    def reset(self) -> None:
        self.state, self.last_q = None, None

    @torch.no_grad()
    def act(self, features: torch.Tensor, alpha: torch.Tensor, explore: float = 0.0) -> int:
        device = next(self.network.parameters()).device  # the learner may sit on a GPU
        q, self.state = self.network(features[None, None].float().to(device),
                                     alpha[None, None].float().to(device), self.state)
        self.last_q = q[0, 0].cpu()
        if explore > 0 and self.rng.random() < explore:
            return int(self.rng.integers(0, q.shape[-1]))
        return int(torch.argmax(self.last_q))


@dataclass(frozen=True)
class UpdateStats:
    loss: float
    mean_q: float


class DqnLearner:
    def __init__(self, config: DqnConfig | None = None, device: str = "cpu", streams: int = 1) -> None:
        self.config = config or DqnConfig()
        self.device = torch.device(device)
        torch.manual_seed(self.config.seed)
        self.online = LstmQNetwork(self.config.actions, self.config.hidden).to(self.device)
        self.target = copy.deepcopy(self.online).requires_grad_(False)
        self.optimiser = adam(self.online.parameters(), self.config.learning_rate)
        self.replay = SequenceReplay(self.config.replay_capacity, streams=streams)
        self.rng = np.random.default_rng(self.config.seed)
        self.updates = 0

    def policy(self) -> QPolicy:
        return QPolicy(self.online, self.rng)

    def ready(self) -> bool:
        return self.replay.can_sample(self.config.sequence)

    def update(self) -> UpdateStats:
        """One gradient step on a batch of replayed sequences."""
        c = self.config
        batch = self.replay.sample(c.batch, c.sequence, self.rng)
        features, alpha = batch.features.to(self.device), batch.alpha.to(self.device)
        with torch.no_grad():  # burn-in: warm the recurrent state up without learning from it
            _, online_state = self.online(features[:c.burn_in], alpha[:c.burn_in])
            _, target_state = self.target(features[:c.burn_in], alpha[:c.burn_in])
            next_q, _ = self.target(features[c.burn_in:], alpha[c.burn_in:], target_state)
        q, _ = self.online(features[c.burn_in:-1], alpha[c.burn_in:-1], online_state)
        actions = batch.actions[c.burn_in:-1].to(self.device)
        rewards = batch.rewards[c.burn_in:-1].to(self.device)
        terminal = batch.terminal[c.burn_in:-1].to(self.device)
        # A final observation (NO_ACTION) can only be a window's last entry, which is not learnt
        # from; were one inside, gather would fail on its -1 rather than learn from it silently.
        taken = q.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
        bootstrap = next_q[1:].max(dim=-1).values
        target = n_step_targets(rewards, terminal, bootstrap, c.gamma, c.n_step)
        loss = torch.nn.functional.smooth_l1_loss(taken, target)
        self.optimiser.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.online.parameters(), c.gradient_clip)
        self.optimiser.step()
        self.updates += 1
        if self.updates % c.target_sync_every == 0:
            self.target.load_state_dict(self.online.state_dict())
        return UpdateStats(float(loss.detach()), float(taken.detach().mean()))

    def state_dict(self) -> dict[str, object]:
        return {"online": self.online.state_dict(), "target": self.target.state_dict(),
                "optimiser": self.optimiser.state_dict(), "updates": self.updates}

    def load_state_dict(self, state: dict[str, object]) -> None:
        self.online.load_state_dict(state["online"])  # type: ignore[arg-type]
        self.target.load_state_dict(state["target"])  # type: ignore[arg-type]
        load_optimiser_state(self.optimiser, state["optimiser"])  # type: ignore[arg-type]
        self.updates = int(state["updates"])  # type: ignore[call-overload]
