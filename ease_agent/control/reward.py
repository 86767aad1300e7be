"""The three rewards of the paper's variants.

- `ease`: intrinsic, r_t = -||c_t - u_t||, the distance from the frame centre to the argmax of
  alpha, each axis divided by the image's size, so r is in [-0.71, 0].
- `supervised`: the twin's AD-VAT tracking reward alone.
- `hybrid`: the sum of the two.
"""

from __future__ import annotations

import math

VARIANTS = ("ease", "hybrid", "supervised")


def intrinsic_reward(point: tuple[float, float], width: int, height: int) -> float:
    dx = (point[0] - width / 2) / width
    dy = (point[1] - height / 2) / height
    return -math.hypot(dx, dy)


def reward(variant: str, point: tuple[float, float], width: int, height: int,
           tracking_reward: float | None = None) -> float:
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; choose one of {', '.join(VARIANTS)}")
    if variant == "ease":
        return intrinsic_reward(point, width, height)
    if tracking_reward is None:
        raise ValueError(f"the {variant!r} reward needs the twin's tracking reward")
    if variant == "supervised":
        return tracking_reward
    return intrinsic_reward(point, width, height) + tracking_reward
