"""What the robot takes from the bus, written once for every node that drives it.

`BaseCommandIntake`: velocity commands and emergency stops, fed into a `BaseSafety` with the
time they arrived (not their stamp: the agent's clock may differ); the e-stop's engage and release
rule is `firmware_bridge.bus.estop`'s, shared with the agent. Both bases and the twin use it.

`JointCommandIntake`: joint and pan/tilt commands, checked against the arm's description (one
bad joint refuses the whole command). The arm driver and the twin use it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from firmware_bridge.bus.estop import EstopIntake
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic
from robot_core.description import ArmDescription, JointCommandError, JointSpec, check_joint_command
from robot_core.safety import BaseSafety

log = logging.getLogger(__name__)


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


@dataclass(frozen=True)
class JointGoals:
    """A checked joint command: the goal angle (rad) per joint, and how long the move should take
    (None: the configured default)."""

    angles: dict[JointSpec, float]
    duration: float | None


class JointCommandIntake:
    def __init__(self, node: Node, arm: ArmDescription) -> None:
        self.arm = arm
        self.joint_commands = node.subscribe(Topic.ARM_JOINT_COMMAND, capacity=32)
        self.pan_tilt_commands = node.subscribe(Topic.PAN_TILT_COMMAND, capacity=32)
        self.accepted = 0
        self.rejected = 0  # well-formed, but outside a limit or naming an unknown joint
        self.last_rejection = ""

    def check(self, names: tuple[str, ...], positions: tuple[float, ...],
              duration: float | None = None) -> JointGoals | None:
        """The goals of one command, or None (counted and logged) when it is refused."""
        try:
            goals = JointGoals(check_joint_command(self.arm, names, positions), duration)
        except JointCommandError as exc:
            self.rejected += 1
            self.last_rejection = str(exc)
            log.warning("joint command rejected: %s", exc)
            return None
        self.accepted += 1
        return goals

    def take(self) -> list[JointGoals]:
        """Every command that arrived since the last call, in order, the refused ones left out."""
        taken: list[JointGoals | None] = []
        while (item := self.joint_commands.recv(timeout=0)) is not None:
            message = item.message
            taken.append(self.check(message.names, message.positions, message.duration))
        while (item := self.pan_tilt_commands.recv(timeout=0)) is not None:
            taken.append(self.check(("pan", "tilt"), (item.message.pan, item.message.tilt)))
        return [goals for goals in taken if goals is not None]

    @property
    def malformed(self) -> int:
        """Joint and pan/tilt payloads refused before they were commands (their subscriptions')."""
        return self.joint_commands.rejected + self.pan_tilt_commands.rejected


def joint_intake_counters(intake: JointCommandIntake) -> dict[str, int]:
    """The intake's counters as every arm status reports them (the driver's and the twin's)."""
    return {"commands": intake.accepted + intake.rejected, "rejected_commands": intake.rejected,
            "malformed_commands": intake.malformed}
