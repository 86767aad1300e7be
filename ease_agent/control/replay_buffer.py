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

Two training environments feed it at once; each writes a ring of its own, so that the entries
of an episode stay consecutive.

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
    """`streams` rings of `capacity // streams` entries, one per environment that feeds it: a
    window must be consecutive entries of one episode, and two environments' episodes arrive
    interleaved, so each writes its own ring."""

    def __init__(self, capacity: int = 50_000, feature_shape: tuple[int, int, int] = FEATURE_SHAPE,
                 streams: int = 1) -> None:
        if streams < 1 or capacity // streams < 2:
            raise ValueError("the replay buffer needs room for at least two entries per stream")
        self.streams, self.ring = streams, capacity // streams
        self.capacity = self.ring * streams
        self.features = torch.empty((self.capacity, *feature_shape), dtype=torch.float16)
        self.alpha = torch.empty((self.capacity, *feature_shape[1:]), dtype=torch.float32)
        self.actions = torch.full((self.capacity,), NO_ACTION, dtype=torch.int64)
        self.rewards = torch.zeros(self.capacity, dtype=torch.float32)
        self.terminal = torch.zeros(self.capacity, dtype=torch.bool)
        self.episode = np.full(self.capacity, -1, dtype=np.int64)
        #: Entries ever written per stream; a stream's newest is at its ring's (total - 1) % ring.
        self.totals = [0] * streams

    def __len__(self) -> int:
        return sum(min(total, self.ring) for total in self.totals)

    def add(self, features: torch.Tensor, alpha: torch.Tensor, action: int, reward: float, terminal: bool,
            episode: int, stream: int = 0) -> None:
        """One observation and what followed it (`action` NO_ACTION for an episode's last)."""
        slot = stream * self.ring + self.totals[stream] % self.ring
        self.features[slot] = features
        self.alpha[slot] = alpha
        self.actions[slot] = action
        self.rewards[slot] = reward
        self.terminal[slot] = terminal
        self.episode[slot] = episode
        self.totals[stream] += 1

    def _windows(self, length: int) -> np.ndarray:
        """(stream, logical start) of every stored window of `length` entries in one episode."""
        found = [np.empty((0, 2), dtype=np.int64)]
        for stream, total in enumerate(self.totals):
            first, last = total - min(total, self.ring), total - length
            if last < first:
                continue
            starts = np.arange(first, last + 1)
            base = stream * self.ring
            ends = starts + length - 1
            same = self.episode[base + starts % self.ring] == self.episode[base + ends % self.ring]
            found.append(np.stack([np.full(int(same.sum()), stream), starts[same]], axis=1))
        return np.concatenate(found)

    def can_sample(self, length: int) -> bool:
        return len(self._windows(length)) > 0

    def sample(self, batch: int, length: int, rng: np.random.Generator) -> SequenceBatch:
        windows = self._windows(length)
        if len(windows) == 0:
            raise ValueError(f"no stored episode has {length} consecutive entries yet")
        chosen = windows[rng.choice(len(windows), size=batch, replace=len(windows) < batch)]
        streams, starts = chosen[:, 0], chosen[:, 1]
        logical = starts[None, :] + np.arange(length)[:, None]
        index = torch.from_numpy(streams[None, :] * self.ring + logical % self.ring)
        return SequenceBatch(self.features[index].float(), self.alpha[index], self.actions[index],
                             self.rewards[index], self.terminal[index])
