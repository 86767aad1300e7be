"""The twin node (`ease twin`): the digital twin on the bus, with exactly the drivers' topics.

Camera frames at 30 fps (each with its depth, as the D435 aligns them, and the ground truth),
odometry and base sensors at 50 Hz (bumpers from contacts, cliffs from rays), joint states at
100 Hz, status at 1 Hz. Velocity commands go through the same `BaseSafety` as on the robot
(watchdog, limits, interlocks, e-stop); joint and pan/tilt commands through the same limit check
as the arm driver. Real time by default (it says when rendering falls behind and publishes the
rate it achieves); `lockstep` advances one frame only after a velocity command, so results do not
depend on the machine's speed. In device mode (`sim_twin.devices`) the twin backs the emulated
firmware instead and the real drivers publish the base and arm topics; the twin still publishes
the camera and the ground truth.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from firmware_bridge.bus.messages import (
    BaseSensors,
    BaseStatus,
    ChargerState,
    DriverState,
    DriverStatus,
    GroundTruth,
    Header,
    JointStates,
    LinkState,
    Odometry,
    Pose2D,
    RawImage,
)
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import CAMERA_FPS, Topic
from robot_core.description import LOCOBOT_WX250S
from robot_core.differential_drive import KOBUKI_WHEELS, DifferentialDrive
from robot_core.intake import BaseCommandIntake, JointCommandIntake, joint_intake_counters
from robot_core.rate import RateMeter
from robot_core.safety import BaseLimits, BaseSafety
from robot_core.sensors import contact_sides
from robot_core.status import StatusPublisher
from sim_twin.devices import TwinDevices
from sim_twin.world import TICK_S, TwinWorld, WorldConfig

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TwinConfig:
    world: WorldConfig = field(default_factory=WorldConfig)
    fps: float = CAMERA_FPS
    lockstep: bool = False
    limits: BaseLimits = field(default_factory=BaseLimits)
    #: Device mode: back emulated firmware on these device paths instead of publishing the base
    #: and arm topics (the drivers publish them).
    kobuki_link: Path | None = None
    dynamixel_link: Path | None = None
    #: Real time: the people stand still, their scripts waiting, until the first velocity
    #: command on the bus, so an agent that takes seconds to load starts where its episode does
    #: (`ease sim`; a lock-step twin waits for the agent anyway).
    hold_people_until_command: bool = False


class Every:
    """Due once per `period` of simulated time."""

    def __init__(self, period: float) -> None:
        self.period, self.next = period, 0.0

    def due(self, now: float) -> bool:
        if now + 1e-9 < self.next:
            return False
        self.next += self.period
        if self.next < now:  # far behind: skip, do not burst
            self.next = now + self.period
        return True


class TwinNode:
    def __init__(self, node: Node, config: TwinConfig) -> None:
        self.node, self.config = node, config
        self.world = TwinWorld(config.world)
        self.safety = BaseSafety(config.limits)
        self.intake = BaseCommandIntake(node, self.safety)
        self.joints = JointCommandIntake(node, LOCOBOT_WX250S)
        self.odometry = DifferentialDrive(KOBUKI_WHEELS)
        out = node.publisher
        self._camera, self._truth = out(Topic.CAMERA_COLOR), out(Topic.SIM_GROUND_TRUTH)
        self._depth = out(Topic.CAMERA_DEPTH)
        self._odometry, self._sensors = out(Topic.BASE_ODOMETRY), out(Topic.BASE_SENSORS)
        self._joints = out(Topic.ARM_JOINT_STATES)
        # Status once a simulated second, each through the drivers' own status publisher.
        self._base_status, self._camera_status, self._arm_status = (
            StatusPublisher(node, topic)
            for topic in (Topic.BASE_STATUS, Topic.CAMERA_STATUS, Topic.ARM_STATUS))
        self.frame_clock, self.base_clock = Every(1.0 / config.fps), Every(0.02)
        self.joint_clock = Every(0.01)
        self.epoch_ns = time.time_ns()
        self.frames = 0
        self.frame_rate = RateMeter()
        self.behind = False
        self.lock = threading.Lock()
        # Its own subscription: in device mode the drivers, not the twin, take the commands.
        self._first_command = (node.subscribe(Topic.BASE_CMD_VEL, newest_only=True)
                               if config.hold_people_until_command and not config.lockstep else None)
        self.world.people_held = self._first_command is not None
        self.devices: TwinDevices | None = None
        if config.kobuki_link is not None and config.dynamixel_link is not None:
            self.devices = TwinDevices(self.world, config.kobuki_link, config.dynamixel_link).start()

    def _stamp(self) -> Header:
        return Header(stamp_ns=self.epoch_ns + round(self.world.time * 1e9), seq=0)

    # -- inputs -------------------------------------------------------------------------------

    def _take_commands(self, now: float) -> None:
        self.intake.take(now)
        for goals in self.joints.take():
            self.world.robot.set_joint_targets({joint.name: angle for joint, angle in goals.angles.items()})

    # -- one tick of simulated time --------------------------------------------------------------

    def tick(self) -> None:
        if self._first_command is not None and self._first_command.recv(0) is not None:
            self.world.people_held, self._first_command = False, None
            log.info("first velocity command: the people start (held %.1f s)", self.world.held_s)
        with self.lock:
            if self.devices is not None:  # the drivers command the robot through the firmware
                self.devices.apply()
            else:
                self._drive_from_the_bus()
            self.world.step(TICK_S)
            if self.devices is not None:
                self.devices.observe()
            now = self.world.time
            if self.devices is None and self.joint_clock.due(now):
                self._publish_joints()
            if self.devices is None and self.base_clock.due(now):
                self._publish_base()
            if self.frame_clock.due(now):
                self._publish_frame()
        self._publish_status(now)

    def _drive_from_the_bus(self) -> None:
        sim = self.world.time
        self._take_commands(sim)
        self.safety.on_sensors(bumper=bool(self.world.bumper()), cliff=bool(self.world.cliff()),
                               wheel_drop=False, now=sim)
        out = self.safety.output(sim, TICK_S)
        self.world.robot.drive(out.linear, out.angular)

    def _publish_frame(self) -> None:
        image, depth = self.world.render_with_depth()
        # Like a camera driver, stamp the frame with the wall clock when it was captured (lock-step
        # runs keep simulated time, which is what their consumers compare).
        stamp_ns = self._stamp().stamp_ns if self.config.lockstep else time.time_ns()
        header = Header(stamp_ns=stamp_ns, seq=self.frames)
        # The depth first, with the colour frame's header, as the D435 aligns them: an agent
        # woken by the colour frame then finds its depth already there.
        self._depth.publish(RawImage.from_depth(depth, header=header), keep_header=True)
        self._camera.publish(RawImage.from_array(image, header=header), keep_header=True)
        truth = self.world.truth()
        self._truth.publish(GroundTruth(
            frame_seq=self.frames, robot=Pose2D(x=truth.robot[0], y=truth.robot[1], theta=truth.robot[2]),
            target=Pose2D(x=truth.target[0], y=truth.target[1], theta=truth.target[2]),
            target_distance=truth.distance, target_bearing=truth.bearing, target_in_view=truth.in_view,
            target_box=tuple(float(v) for v in truth.box) if truth.box else None,
            action=truth.action.action.name, action_index=truth.action.index,
            action_start_ns=self.epoch_ns + round(truth.action.start * 1e9),
            scenario=self.world.scenario.name))
        self.frames += 1
        self.frame_rate.tick(time.monotonic())

    def _publish_base(self) -> None:
        x, y, theta = self.odometry.update(*self.world.robot.wheel_angles())
        linear, angular = self.world.robot.velocity()
        self._odometry.publish(Odometry(x=x, y=y, theta=theta, linear_x=linear, angular_z=angular))
        bumper, cliff = self.world.bumper(), self.world.cliff()
        self._sensors.publish(BaseSensors(
            bumper=contact_sides(bumper), cliff=contact_sides(cliff),
            battery_voltage=16.2, battery_percent=91.0, charger=ChargerState.DISCHARGING))

    def _publish_joints(self) -> None:
        positions, velocities = self.world.robot.joint_states()
        self._joints.publish(JointStates(names=self.world.robot.JOINTS, positions=tuple(positions),
                                         velocities=tuple(velocities), efforts=()))

    def _publish_status(self, now: float) -> None:
        """Due once a simulated second: the camera's, and in body mode the base's and the arm's."""
        def camera() -> DriverStatus:
            rate = self.frame_rate.rate_hz(time.monotonic())
            behind = f"rendering behind real time: {rate:.1f} of {self.config.fps:g} fps"
            return DriverStatus(
                driver="camera", state=DriverState.DEGRADED if self.behind else DriverState.RUNNING,
                rate_hz=rate, counters={"frames": self.frames}, faults=(behind,) if self.behind else (),
                detail=f"twin {self.world.scenario.name} seed {self.config.world.seed} "
                       f"{self.config.world.width}x{self.config.world.height}")

        self._camera_status.publish(now, camera)
        if self.devices is not None:
            return  # the drivers report the base and the arm
        self._base_status.publish(now, lambda: BaseStatus(
            link=LinkState.ALIVE, firmware_version="twin", counters={
                **self.safety.counter_values(), "rejected_commands": self.intake.rejected},
            faults=tuple(self.safety.active_faults()), estop_latched=self.safety.estop_latched))
        self._arm_status.publish(now, lambda: DriverStatus(
            driver="arm", state=DriverState.RUNNING, rate_hz=100.0,
            counters=joint_intake_counters(self.joints)))

    # -- the loop --------------------------------------------------------------------------------

    def run(self, stop: threading.Event, duration: float | None = None) -> None:
        started = time.monotonic()
        while not stop.is_set() and (duration is None or self.world.time < duration):
            if self.config.lockstep:
                frames = self.frames
                while self.frames == frames and not stop.is_set():
                    self.tick()
                self._wait_for_command(stop)
                continue
            self.tick()
            lag = self.world.time - (time.monotonic() - started)
            if lag > 0:
                stop.wait(lag)
                self.behind = False
            elif lag < -0.25 and not self.behind:
                self.behind = True
                log.warning("the twin is %.2f s behind real time; publishing the rate it achieves", -lag)

    def _wait_for_command(self, stop: threading.Event) -> None:
        """Lock-step: the next frame waits for the agent's command on this one."""
        while not stop.is_set():
            item = self.intake.commands.recv(timeout=0.5)
            if item is not None:
                self.safety.on_command(item.message.linear_x, item.message.angular_z, self.world.time)
                return

    def close(self) -> None:
        if self.devices is not None:
            self.devices.stop()
        self.world.close()
