"""Experience replay for a recurrent Q-network: whole sequences, with burn-in.

Each stored entry is one observation {f_t, alpha_t} with the action taken on it, the reward
that followed and whether the episode ended there (the target was lost). When an episode ends,
its final observation is stored too (without an action), so every entry that has an action also
has its successor in the same episode.

Sampling returns windows of `burn_in + unroll + 1` consecutive entries of one episode. The
learner runs the LSTM from a zero state over the first `burn_in` entries without learning from
them (to warm the recurrent state up), learns from the next `unroll`, and uses the last only as
a successor. That is R2D2's "zero state + burn-in": storing the recurrent state instead would go
stale as the network changes, and whole-episode sequences would cost 500 LSTM steps an update.

Features are kept as float16 (a 320 x 7 x 7 map is 31 KB; the paper's 50,000 entries 1.5 GB),
allocated lazily by the operating system as the buffer fills.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

FEATURE_SHAPE = (320, 7, 7)
NO_ACTION = -1


@dataclass(frozen=True)
class SequenceBatch:
    features: torch.Tensor  # T x B x 320 x 7 x 7, float32
    alpha: torch.Tensor  # T x B x 7 x 7
    actions: torch.Tensor  # T x B (NO_ACTION on a final observation)
    rewards: torch.Tensor  # T x B
    terminal: torch.Tensor  # T x B, the episode ended after this step


class SequenceReplay:
    def __init__(self, capacity: int = 50_000, feature_shape: tuple[int, int, int] = FEATURE_SHAPE) -> None:
        if capacity < 2:
            raise ValueError("the replay buffer needs room for at least two entries")
        self.capacity = capacity
        self.features = torch.empty((capacity, *feature_shape), dtype=torch.float16)
        self.alpha = torch.empty((capacity, *feature_shape[1:]), dtype=torch.float32)
        self.actions = torch.full((capacity,), NO_ACTION, dtype=torch.int64)
        self.rewards = torch.zeros(capacity, dtype=torch.float32)
        self.terminal = torch.zeros(capacity, dtype=torch.bool)
        self.episode = np.full(capacity, -1, dtype=np.int64)
        self.total = 0  # entries ever written; the newest is at (total - 1) % capacity

    def __len__(self) -> int:
        return min(self.total, self.capacity)

    def add(self, features: torch.Tensor, alpha: torch.Tensor, action: int, reward: float, terminal: bool,
            episode: int) -> None:
        """One observation and what followed it (`action` NO_ACTION for an episode's last)."""
        slot = self.total % self.capacity
        self.features[slot] = features
        self.alpha[slot] = alpha
        self.actions[slot] = action
        self.rewards[slot] = reward
        self.terminal[slot] = terminal
        self.episode[slot] = episode
        self.total += 1

    def _windows(self, length: int) -> np.ndarray:
        """Logical start indices of every stored window of `length` entries in one episode."""
        first, last = self.total - len(self), self.total - length
        if last < first:
            return np.empty(0, dtype=np.int64)
        starts = np.arange(first, last + 1)
        same = self.episode[starts % self.capacity] == self.episode[(starts + length - 1) % self.capacity]
        return starts[same]

    def can_sample(self, length: int) -> bool:
        return len(self._windows(length)) > 0

    def sample(self, batch: int, length: int, rng: np.random.Generator) -> SequenceBatch:
        windows = self._windows(length)
        if len(windows) == 0:
            raise ValueError(f"no stored episode has {length} consecutive entries yet")
        starts = rng.choice(windows, size=batch, replace=len(windows) < batch)
        index = torch.from_numpy((starts[None, :] + np.arange(length)[:, None]) % self.capacity)
        return SequenceBatch(self.features[index].float(), self.alpha[index], self.actions[index],
                             self.rewards[index], self.terminal[index])
