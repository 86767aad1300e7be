"""Kobuki motion as its firmware speaks it: (v, w) to Base Control's (speed, radius) and back,
the wheel geometry and encoder ticks. Wheel speeds and odometry are `robot_core.differential_drive`'s."""

from __future__ import annotations

import math

WHEEL_RADIUS_M = 0.035
WHEELBASE_M = 0.23
RADIANS_PER_TICK = 0.002436916871  # wheel rotation per tick
MAX_LINEAR_M_S = 0.70
MAX_ANGULAR_RAD_S = math.radians(180.0)
_EPSILON = 1e-4


def _clamp_int16(value: float) -> int:
    return max(-32768, min(32767, int(round(value))))


def velocity_to_speed_radius(v: float, w: float) -> tuple[int, int]:
    """Body velocity (m/s, rad/s) to Base Control's (speed mm/s, radius mm), as the vendor does."""
    if not (math.isfinite(v) and math.isfinite(w)):
        raise ValueError(f"velocity must be finite, got v={v} w={w}")
    half_base_mm = 1000.0 * WHEELBASE_M / 2.0
    if abs(w) < _EPSILON:
        return _clamp_int16(1000.0 * v), 0
    radius = 1000.0 * v / w
    if abs(v) < _EPSILON or abs(radius) <= 1.0:
        return _clamp_int16(half_base_mm * w), 1  # spin in place; the sign rides in speed
    speed = (radius + half_base_mm) * w if radius > 0 else (radius - half_base_mm) * w
    return _clamp_int16(speed), _clamp_int16(radius)


def speed_radius_to_velocity(speed: int, radius: int) -> tuple[float, float]:
    """What the firmware makes of Base Control: body velocity (m/s, rad/s), the inverse of
    `velocity_to_speed_radius` up to its rounding. `speed` is the outer wheel's (mm/s); the arc's
    centre is on the left for a positive radius."""
    half_base_mm = 1000.0 * WHEELBASE_M / 2.0
    if radius == 0:
        return speed / 1000.0, 0.0
    if radius == 1:
        return 0.0, speed / half_base_mm
    w = speed / (radius + math.copysign(half_base_mm, radius))
    return w * radius / 1000.0, w


def tick_delta(current: int, last: int) -> int:
    """Signed change of a 16-bit counter that wraps."""
    delta = (current - last) & 0xFFFF
    return delta - 0x10000 if delta >= 0x8000 else delta
