"""The seven motion primitives of the paper (AD-VAT's action set), as LoCoBot velocities.

AD-VAT's (cm/s, deg/s): forward (100, 0), backward (-100, 0), forward-left (50, 15),
forward-right (50, -15), turn left (0, 30), turn right (0, -30), stop (0, 0). Scaled to the
Kobuki by `PrimitiveConfig`: linear x0.3 by default (1 m/s becomes 0.3 m/s, under the 0.7 m/s
limit and gentle indoors); the turn rates are kept (30 deg/s is well under the Kobuki's 180 deg/s).
The order is the action index of the Q-network and of the twin's gymnasium environments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

NAMES = ("forward", "backward", "stop", "turn_left", "turn_right", "forward_left", "forward_right")


@dataclass(frozen=True)
class Primitive:
    name: str
    linear: float  # m/s
    angular: float  # rad/s


@dataclass(frozen=True)
class PrimitiveConfig:
    linear_scale: float = 0.3  # AD-VAT's 1 m/s forward becomes this many m/s
    turn_deg_s: float = 30.0  # turn left / right
    arc_turn_deg_s: float = 15.0  # forward-left / forward-right

    def __post_init__(self) -> None:
        turns_ok = 0 < self.turn_deg_s <= 180 and 0 < self.arc_turn_deg_s <= 180
        if not (0 < self.linear_scale <= 0.7 and turns_ok):
            raise ValueError("primitive velocities must be positive and within the Kobuki's limits "
                             "(0.7 m/s, 180 deg/s)")

    def primitives(self) -> tuple[Primitive, ...]:
        v, turn, arc = self.linear_scale, math.radians(self.turn_deg_s), math.radians(self.arc_turn_deg_s)
        return (Primitive("forward", v, 0.0), Primitive("backward", -v, 0.0), Primitive("stop", 0.0, 0.0),
                Primitive("turn_left", 0.0, turn), Primitive("turn_right", 0.0, -turn),
                Primitive("forward_left", 0.5 * v, arc), Primitive("forward_right", 0.5 * v, -arc))


PRIMITIVES: tuple[Primitive, ...] = PrimitiveConfig().primitives()
INDEX = {name: index for index, name in enumerate(NAMES)}
