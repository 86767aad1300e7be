"""Uncertainty of the figures `ease eval` reports over a handful of episodes.

- A mean (AR, AL, the in-view share) gets the sample standard deviation (n - 1) and Student's t
  interval, mean +- t(1 - a/2, n - 1) s / sqrt(n): with 20 episodes the normal approximation's is
  about 7 % too narrow, with 3 episodes 2.2 times.
- A share of episodes (kept to the end) gets Wilson's score interval, which stays inside [0, 1]
  and is not empty at 0 of n or n of n, where the normal (Wald) interval collapses to a point.

Fewer than two values have no spread and no interval: those fields are None. A t interval of a
bounded figure (AL between 0 and the horizon, a share between 0 and 1) is clipped to its range:
with few, skewed episodes it would otherwise reach past what any episode can score.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass

from scipy.stats import norm
from scipy.stats import t as student_t

CONFIDENCE = 0.95


@dataclass(frozen=True)
class MeanEstimate:
    mean: float
    std: float | None  # sample standard deviation (n - 1); None below two values
    low: float | None  # the confidence interval; None below two values
    high: float | None
    n: int

    def as_dict(self, digits: int = 3) -> dict[str, object]:
        def rounded(value: float | None) -> float | None:
            return None if value is None else round(value, digits)

        interval = None if self.low is None else [rounded(self.low), rounded(self.high)]
        return {"mean": round(self.mean, digits), "std": rounded(self.std), "ci95": interval}


@dataclass(frozen=True)
class ShareEstimate:
    share: float
    count: int  # episodes with the property
    n: int
    low: float  # Wilson's interval
    high: float

    def as_dict(self, digits: int = 3) -> dict[str, object]:
        return {"share": round(self.share, digits), "count": self.count,
                "ci95": [round(self.low, digits), round(self.high, digits)]}


def _check(confidence: float) -> None:
    if not 0 < confidence < 1:
        raise ValueError(f"the confidence level lies strictly between 0 and 1, not {confidence}")


def t_interval(values: Sequence[float], confidence: float = CONFIDENCE,
               bounds: tuple[float, float] = (-math.inf, math.inf)) -> MeanEstimate:
    """The mean of `values` with Student's t interval at `confidence`, clipped to `bounds`."""
    _check(confidence)
    if not values:
        raise ValueError("no values to estimate a mean from")
    n, mean = len(values), statistics.fmean(values)
    if n < 2:
        return MeanEstimate(mean, None, None, None, n)
    std = statistics.stdev(values)
    half = float(student_t.ppf(0.5 + confidence / 2, n - 1)) * std / math.sqrt(n)
    return MeanEstimate(mean, std, max(bounds[0], mean - half), min(bounds[1], mean + half), n)


def wilson_interval(count: int, n: int, confidence: float = CONFIDENCE) -> ShareEstimate:
    """`count` of `n` episodes, with Wilson's score interval at `confidence`."""
    _check(confidence)
    if n < 1 or not 0 <= count <= n:
        raise ValueError(f"a share needs 0 <= count <= n and n >= 1, not {count} of {n}")
    z = float(norm.ppf(0.5 + confidence / 2))
    share = count / n
    centre = (share + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(share * (1 - share) / n + z * z / (4 * n * n))
    # Rounding can push an end a hair past [0, 1] at 0 or n of n.
    return ShareEstimate(share, count, n, max(0.0, centre - half), min(1.0, centre + half))
