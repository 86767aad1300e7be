"""The base's contact sensors as the bus reports them, for the Kobuki driver and the twin alike."""

from __future__ import annotations

from firmware_bridge.bus.messages import LeftCentreRight


def contact_sides(bits: int) -> LeftCentreRight:
    """Kobuki bumper or cliff bits (0x01 right, 0x02 centre, 0x04 left) as sides."""
    return LeftCentreRight(left=bool(bits & 0x04), centre=bool(bits & 0x02), right=bool(bits & 0x01))
