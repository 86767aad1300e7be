"""The pan/tilt head: steady while the base turns, a quick jump when the person nears the edge.

The LoCoBot's camera sits on a pan/tilt head that the paper's agent never moves. Moving it is
not free for EASE: a turning camera makes every edge in view an error of the predictor, and
the focus point u_t (the error map's argmax) leaves the person for them. Panning the head every
frame towards u_t lost the person in every office session measured (`docs/control.md`, "The
camera head"). So the head moves the way eyes do:

- it is held steady in the world while the base turns under it (a vestibulo-ocular reflex: the
  head turns against the base's own commanded turn), so the base's turning no longer moves the
  scene across the image and is no longer an error;
- when the tracked focus drifts more than `saccade_above_rad` off the optical axis, the head
  jumps to face it (a saccade), and the agent takes no focus measurement until the jump is over
  and the image has settled (saccadic suppression): the jump's own error is never attended.

The base steers on the person's bearing from the base (the head's pan plus the focus's bearing
in the image), so it turns to face where the head looks, and the reflex brings the head back to
centre as it does. No label anywhere: the head follows the EASE signal's own track. The tilt
stays level: the focus steering reads distance from the focus row through a level camera
(`steering.distance_of`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ease_agent.control.steering import bearing_of, focal_px
from firmware_bridge.bus.topics import FRAME_S
from robot_core.description import LOCOBOT_WX250S

_PAN = next(j for j in LOCOBOT_WX250S.joints if j.name == "pan")


@dataclass(frozen=True)
class HeadConfig:
    #: A saccade when the tracked focus is this far off the optical axis: the head jumps to face it.
    saccade_above_rad: float = math.radians(12.0)
    #: How fast the pan servo turns (the twin's: pi rad/s): how many frames a jump takes.
    servo_rate_rad_s: float = math.pi
    #: Frames after a jump has ended with no focus measurement: the image and the predictor's
    #: error (which compares the frame with one from before the jump) settle.
    settle_frames: int = 2
    #: Turn the head against the base's commanded turn, so the camera holds its direction.
    stabilise: bool = True
    #: The pan range used, within the servo's own limits (+-90 deg on the LoCoBot).
    pan_limits_rad: tuple[float, float] = field(default_factory=lambda: (_PAN.min_rad, _PAN.max_rad))
    tilt_rad: float = 0.0  # level
    dt: float = FRAME_S

    def __post_init__(self) -> None:
        low, high = self.pan_limits_rad
        if not (_PAN.min_rad <= low < high <= _PAN.max_rad):
            raise ValueError(f"pan limits {self.pan_limits_rad} must lie within the servo's "
                             f"({_PAN.min_rad:.3f}, {_PAN.max_rad:.3f}) rad")
        if self.saccade_above_rad <= 0.0 or self.servo_rate_rad_s <= 0.0 or self.dt <= 0.0:
            raise ValueError("the saccade threshold, the servo's rate and the frame time must be positive")
        if self.settle_frames < 0:
            raise ValueError(f"settle_frames cannot be negative, got {self.settle_frames}")


class HeadController:
    """The pan angle to command, frame by frame."""

    def __init__(self, config: HeadConfig | None = None) -> None:
        self.config = config or HeadConfig()
        self.pan = 0.0
        self.blind = 0  # frames still to go without a focus measurement (a jump under way)
        self.saccades = 0
        #: How far the last step turns the camera in the world (rad, left positive).
        self.turned = 0.0
        self._base_turn = 0.0  # the base's turn the last step's reflex took
        self._before = (0.0, 0, 0)  # pan, blind, saccades before the last step, for `undo`

    def reset(self) -> None:
        self.pan, self.blind, self.saccades, self.turned, self._base_turn = 0.0, 0, 0, 0.0, 0.0
        self._before = (0.0, 0, 0)

    def _within_limits(self, pan: float) -> float:
        low, high = self.config.pan_limits_rad
        return max(low, min(high, pan))

    @property
    def looking(self) -> bool:
        """Whether this frame's focus may be measured: no jump under way or settling."""
        return self.blind == 0

    def step(self, track_x: float | None, width: int, base_turn: float) -> float:
        """The head's command for the coming frame, given the tracked focus's image column
        (None: no track yet) and the base's turn just commanded for the same frame (rad, left
        positive). Returns how far the camera turns in the world by it (rad, left positive):
        the jump, if there is one; the base's turn, as far as the pan range cannot take it."""
        c = self.config
        self._before, self._base_turn = (self.pan, self.blind, self.saccades), base_turn
        was_blind = self.blind > 0
        self.blind = max(0, self.blind - 1)
        held = self.pan - base_turn if c.stabilise else self.pan
        jump = 0.0
        if track_x is not None and not was_blind:
            bearing = bearing_of(track_x, width)
            if abs(bearing) > c.saccade_above_rad:
                jump = bearing
        pan = self._within_limits(held + jump)
        executed = abs(pan - self._within_limits(held))
        if jump and executed > 1e-3:
            self.saccades += 1
            self.blind = math.ceil(executed / (c.servo_rate_rad_s * c.dt)) + c.settle_frames
        self.turned, self.pan = pan - self.pan + base_turn, pan
        return self.turned

    def undo(self) -> None:
        """The last step's command was not sent (the agent held the robot): as if it never was."""
        self.pan, self.blind, self.saccades = self._before
        self.turned = 0.0

    def base_turned(self, actual: float) -> None:
        """The base turns `actual` (rad) in the coming frame, not what the last step was told (the
        command filter's limits on the live robot): the reflex turns against the real turn."""
        if not self.config.stabilise or actual == self._base_turn:
            return
        self.pan = self._within_limits(self.pan + self._base_turn - actual)
        self._base_turn = actual

    def base_bearing(self, x: float, width: int) -> float:
        """The focus's bearing from the base's heading: the head's pan plus its bearing in the image."""
        return self.pan + bearing_of(x, width)


def column_after_pan(x: float, width: int, turned: float) -> float:
    """Where a still point seen at column `x` is seen after the camera pans by `turned` (rad,
    left positive: the point moves right), through the pinhole camera of `steering.focal_px`."""
    bearing = bearing_of(x, width) - turned
    return width / 2 - focal_px(width) * math.tan(max(-1.5, min(1.5, bearing)))
