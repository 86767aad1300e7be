"""The pan/tilt head keeps the focus point centred: a fast loop on the EASE signal itself.

The LoCoBot's camera sits on a pan/tilt head that the paper's agent never moves. Here the head
pans towards the Kalman-filtered focus point u_t every frame (still no label: u_t is the error
map's own argmax), while the base follows the head: the base steers on the person's bearing from
the base (the head's pan plus the focus's bearing in the image), so the body turns to bring the
head back to centre. The head turns faster than the base, so a person crossing the view stays
in it while the base catches up. The tilt stays level: the focus steering reads distance from
the focus row through a level camera (`steering.distance_of`).

A turn of the head moves the whole image: the target filter is told (`column_after_pan`), so the
track does not read the head's own motion as the person's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from drivers.locobot.robots import LOCOBOT_WX250S
from ease_agent.control.steering import bearing_of, focal_px

_PAN = next(j for j in LOCOBOT_WX250S.joints if j.name == "pan")


@dataclass(frozen=True)
class HeadConfig:
    #: The share of the focus's bearing off the optical axis the head turns per frame: the rest
    #: waits for the next frame's measurement (a full correction chases the focus's noise).
    gain: float = 0.4
    #: The fastest the head is asked to turn: under the pan servo's (the twin's servo, pi rad/s),
    #: so it keeps up with every command within a frame, and the image shift it is told is true.
    max_rate_rad_s: float = 2.5
    #: The pan range used, within the servo's own limits (+-90 deg on the LoCoBot).
    pan_limits_rad: tuple[float, float] = field(default_factory=lambda: (_PAN.min_rad, _PAN.max_rad))
    #: Focus bearings smaller than this are left alone: the head does not hunt around the centre.
    deadband_rad: float = math.radians(2.0)
    tilt_rad: float = 0.0  # level
    dt: float = 1.0 / 30.0

    def __post_init__(self) -> None:
        low, high = self.pan_limits_rad
        if not (_PAN.min_rad <= low < high <= _PAN.max_rad):
            raise ValueError(f"pan limits {self.pan_limits_rad} must lie within the servo's "
                             f"({_PAN.min_rad:.3f}, {_PAN.max_rad:.3f}) rad")
        if not 0.0 < self.gain <= 1.0:
            raise ValueError(f"head gain is a share in (0, 1], got {self.gain}")
        if self.max_rate_rad_s <= 0.0 or self.deadband_rad < 0.0 or self.dt <= 0.0:
            raise ValueError("head rate and frame time must be positive and the deadband not negative")


class HeadController:
    """The pan angle to command, frame by frame, from the focus point's image column."""

    def __init__(self, config: HeadConfig | None = None) -> None:
        self.config = config or HeadConfig()
        self.pan = 0.0

    def reset(self) -> None:
        self.pan = 0.0

    def follow(self, x: float, width: int) -> float:
        """Turn towards the focus at image column `x` (limited in rate and range); returns by
        how much the head turned this frame (rad, left positive)."""
        c = self.config
        bearing = bearing_of(x, width)
        if abs(bearing) <= c.deadband_rad:
            return 0.0
        most = c.max_rate_rad_s * c.dt
        turn = max(-most, min(most, c.gain * bearing))
        low, high = c.pan_limits_rad
        pan = max(low, min(high, self.pan + turn))
        turned, self.pan = pan - self.pan, pan
        return turned

    def base_bearing(self, x: float, width: int) -> float:
        """The focus's bearing from the base's heading: the head's pan plus its bearing in the image."""
        return self.pan + bearing_of(x, width)


def column_after_pan(x: float, width: int, turned: float) -> float:
    """Where a still point seen at column `x` is seen after the camera pans by `turned` (rad,
    left positive: the point moves right), through the pinhole camera of `steering.focal_px`."""
    bearing = bearing_of(x, width) - turned
    return width / 2 - focal_px(width) * math.tan(max(-1.5, min(1.5, bearing)))
