"""The seven motion primitives of the paper (AD-VAT's action set), as LoCoBot velocities.

AD-VAT's (cm/s, deg/s): forward (100, 0), backward (-100, 0), forward-left (50, 15),
forward-right (50, -15), turn left (0, 30), turn right (0, -30), stop (0, 0). Scaled to the
Kobuki: linear x0.3 (1 m/s becomes 0.3 m/s, under the 0.7 m/s limit and gentle indoors); the
turn rates are kept (30 deg/s is well under the Kobuki's 180 deg/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Primitive:
    name: str
    linear: float  # m/s
    angular: float  # rad/s


LINEAR_SCALE = 0.3
PRIMITIVES: tuple[Primitive, ...] = (
    Primitive("forward", 1.0 * LINEAR_SCALE, 0.0),
    Primitive("backward", -1.0 * LINEAR_SCALE, 0.0),
    Primitive("stop", 0.0, 0.0),
    Primitive("turn_left", 0.0, math.radians(30)),
    Primitive("turn_right", 0.0, math.radians(-30)),
    Primitive("forward_left", 0.5 * LINEAR_SCALE, math.radians(15)),
    Primitive("forward_right", 0.5 * LINEAR_SCALE, math.radians(-15)),
)
