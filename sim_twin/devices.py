"""Device mode: the twin's physics behind the emulated firmware, so the real drivers (over
pseudo-terminals) move the simulated robot: `ease twin --devices`.

The virtual Kobuki and the virtual servos talk to these bodies from their own threads, while
the twin's loop steps the world. pybullet is not thread-safe, and a firmware thread must never
wait for a render (a servo that answers 20 ms late is a missing servo), so the twin's loop hands
commands over and publishes a snapshot of the robot after every step, under its lock; the
firmware threads only read the latest snapshot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from emulators.kobuki_body import KobukiReadings
from emulators.virtual_dynamixel import VirtualDynamixelBus, servos_of
from emulators.virtual_kobuki import VirtualKobuki, VirtualKobukiConfig
from firmware_bridge.protocols.dynamixel.control_table import radians_to_ticks, ticks_to_radians
from robot_core.description import LOCOBOT_WX250S
from sim_twin.world import TwinWorld


@dataclass(frozen=True)
class RobotSnapshot:
    base: KobukiReadings
    joints: dict[str, tuple[float, float]]  # name -> (rad, rad/s)


class TwinKobukiBody:
    """The virtual Kobuki's body: wheel speeds to the simulated wheels, sensors from the world."""

    def __init__(self, devices: TwinDevices) -> None:
        self.devices = devices
        self.wheel_speeds = (0.0, 0.0)

    def set_wheel_speeds(self, left_m_s: float, right_m_s: float) -> None:
        self.wheel_speeds = (left_m_s, right_m_s)  # applied by the twin's loop

    def advance(self, dt: float) -> KobukiReadings:
        return self.devices.snapshot.base  # the world advances in the twin's loop


class TwinJointBody:
    """One virtual servo's joint: goals to the simulated joint, positions from it (in ticks)."""

    def __init__(self, devices: TwinDevices, joint: str, commands: bool) -> None:
        self.devices, self.joint, self.commands = devices, joint, commands

    def move_to(self, goal: float, duration: float, now: float) -> None:
        if self.commands:  # a shadow follows its master and commands nothing itself
            self.devices.joint_targets[self.joint] = ticks_to_radians(round(goal))

    def hold(self, now: float) -> None:
        self.move_to(self.sample(now)[0], 0.0, now)

    def sample(self, now: float) -> tuple[float, float]:
        position, velocity = self.devices.snapshot.joints[self.joint]
        return radians_to_ticks(position), velocity * 4096 / (2 * math.pi)


class TwinDevices:
    """The virtual Kobuki and Dynamixel bus on these device paths, backed by the twin."""

    def __init__(self, world: TwinWorld, kobuki_link: Path, dynamixel_link: Path) -> None:
        self.world = world
        self.base = TwinKobukiBody(self)
        self.joint_targets: dict[str, float] = {}
        self.snapshot = self._take_snapshot()
        kobuki_link.parent.mkdir(parents=True, exist_ok=True)
        dynamixel_link.parent.mkdir(parents=True, exist_ok=True)
        self.kobuki = VirtualKobuki(VirtualKobukiConfig(link=kobuki_link), body=self.base)
        self.servos = VirtualDynamixelBus(servos_of(LOCOBOT_WX250S), link=dynamixel_link)
        for joint in LOCOBOT_WX250S.joints:
            self.servos.servo(joint.servo_id).body = TwinJointBody(self, joint.name, commands=True)
            for shadow in joint.shadow_ids:  # a shadow turns with its master
                self.servos.servo(shadow).body = TwinJointBody(self, joint.name, commands=False)

    def start(self) -> TwinDevices:
        self.kobuki.start()
        self.servos.start()
        return self

    def _take_snapshot(self) -> RobotSnapshot:
        robot = self.world.robot
        left, right = robot.wheel_angles()
        _, _, heading = robot.pose()
        _, yaw_rate = robot.velocity()
        positions, velocities = robot.joint_states()
        return RobotSnapshot(
            base=KobukiReadings(left_wheel_rad=left, right_wheel_rad=right, heading_rad=heading,
                                angular_rate_rad_s=yaw_rate, bumper=self.world.bumper(),
                                cliff=self.world.cliff()),
            joints={n: (pos, vel) for n, pos, vel in zip(robot.JOINTS, positions, velocities, strict=True)})

    def apply(self) -> None:
        """Hand the firmware's latest commands to the simulated robot (the twin's loop, locked)."""
        self.world.robot.set_wheel_speeds(*self.base.wheel_speeds)
        if self.joint_targets:
            self.world.robot.set_joint_targets(dict(self.joint_targets))

    def observe(self) -> None:
        """After a step: the robot as the firmware will report it until the next step."""
        self.snapshot = self._take_snapshot()

    def stop(self) -> None:
        self.kobuki.stop()
        self.servos.stop()
