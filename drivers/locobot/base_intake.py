"""What every base driver takes from the bus: velocity commands and emergency stops, fed into
its `BaseSafety` with the time they arrived (not their stamp: the agent's clock may differ)."""

from __future__ import annotations

from drivers.locobot.safety import BaseSafety
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic


class BaseCommandIntake:
    def __init__(self, node: Node, safety: BaseSafety) -> None:
        self.safety = safety
        self.commands = node.subscribe(Topic.BASE_CMD_VEL, capacity=32)
        self.estops = node.subscribe(Topic.SAFETY_ESTOP, capacity=32)

    def take(self, now: float) -> None:
        while (item := self.commands.recv(timeout=0)) is not None:
            self.safety.on_command(item.message.linear_x, item.message.angular_z, now)
        while (item := self.estops.recv(timeout=0)) is not None:
            self.safety.on_estop(item.message.engaged, now, item.message.reason)

    @property
    def rejected(self) -> int:
        """Commands and e-stops that failed validation (never executed)."""
        return self.commands.rejected + self.estops.rejected
