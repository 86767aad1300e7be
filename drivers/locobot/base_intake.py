"""What every base driver takes from the bus: velocity commands and emergency stops, fed into
its `BaseSafety` with the time they arrived (not their stamp: the agent's clock may differ).
The e-stop's engage and release rule is `firmware_bridge.bus.estop`'s, shared with the agent."""

from __future__ import annotations

from drivers.locobot.safety import BaseSafety
from firmware_bridge.bus.estop import EstopIntake
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic


class BaseCommandIntake:
    def __init__(self, node: Node, safety: BaseSafety) -> None:
        self.safety = safety
        self.commands = node.subscribe(Topic.BASE_CMD_VEL, capacity=32)
        self.estops = EstopIntake(node, safety.estop)

    def take(self, now: float) -> None:
        while (item := self.commands.recv(timeout=0)) is not None:
            self.safety.on_command(item.message.linear_x, item.message.angular_z, now)
        if self.estops.take():
            self.safety.released(now)

    @property
    def rejected(self) -> int:
        """Commands and e-stops that failed validation (never executed)."""
        return self.commands.rejected + self.estops.rejected
