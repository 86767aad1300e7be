"""The CANopen base driver: two CiA 402 velocity-mode wheel drives as a differential drive.

Same topics and the same `BaseSafety` as the Kobuki driver. The drives' heartbeats stand in for
the Kobuki's liveness rule: a silent drive, or one in FAULT, stops the base; the driver tries to
bring it back every few seconds, and after that only a fresh command moves the base. This base
has no bumpers or cliff sensors, so it publishes no sensors message.

The drives keep their last target velocity when this process dies: `ease drive` then sends them
a quick stop itself (`failsafe.stop_canopen_base`), and a restarted driver enables them again
from target zero.
"""

from __future__ import annotations

import logging
import threading
import time

from drivers.locobot.config import CanopenBaseConfig
from drivers.locobot.errors import DeviceRefused
from firmware_bridge.bus.messages import BaseStatus, LinkState, Odometry
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic
from firmware_bridge.links.can import CanConfig, CanLinkError, open_network
from firmware_bridge.protocols import cia402
from robot_core.differential_drive import DifferentialDrive, WheelGeometry
from robot_core.intake import BaseCommandIntake
from robot_core.safety import BaseSafety
from robot_core.status import StatusPublisher

log = logging.getLogger(__name__)
RECOVERY_PERIOD_S = 2.0


class CanopenBaseDriver:
    def __init__(self, node: Node, config: CanopenBaseConfig) -> None:
        self.config = config
        try:
            self.network = open_network(CanConfig(config.interface, config.channel))
        except CanLinkError as exc:
            raise DeviceRefused(str(exc)) from None
        self.left = cia402.WheelDrive(self.network, cia402.WheelDriveConfig(
            config.left_node, config.counts_per_revolution))
        self.right = cia402.WheelDrive(self.network, cia402.WheelDriveConfig(
            config.right_node, config.counts_per_revolution))
        self.safety = BaseSafety(config.limits)
        self.intake = BaseCommandIntake(node, self.safety)
        self.kinematics = DifferentialDrive(WheelGeometry(config.wheel_radius, config.track))
        self._odometry_out = node.publisher(Topic.BASE_ODOMETRY)
        self.status = StatusPublisher(node, Topic.BASE_STATUS)
        self.state = LinkState.CONNECTING
        self.fault = ""
        self.recoveries = 0
        self._next_recovery = 0.0
        self._sign = -1.0 if config.left_inverted else 1.0
        try:
            self._bring_up()
        except (cia402.DriveError, OSError) as exc:
            raise DeviceRefused(f"wheel drives on {config.channel} did not come up: {exc}") from None

    def _bring_up(self) -> None:
        for drive in (self.left, self.right):
            drive.start_heartbeat_monitor()
            drive.enable()
        self.state = LinkState.ALIVE
        self.fault = ""

    def _wheels(self) -> tuple[float, float]:
        return self._sign * self.left.position(), self.right.position()

    def step(self, now: float, dt: float) -> None:
        self.intake.take(now)
        try:
            if not (self.left.alive and self.right.alive):
                raise cia402.HeartbeatLostError("a wheel drive's heartbeat stopped")
            out = self.safety.output(now, dt)
            left, right = self.kinematics.geometry.wheel_rates(out.linear, out.angular)
            self.left.set_velocity(self._sign * left)
            self.right.set_velocity(right)
            x, y, theta = self.kinematics.update(*self._wheels())
            linear, angular = self.kinematics.geometry.body_velocity_of_rates(
                self._sign * self.left.velocity(), self.right.velocity())
            self._odometry_out.publish(Odometry(x=x, y=y, theta=theta, linear_x=linear, angular_z=angular))
        except (cia402.DriveError, OSError) as exc:  # SDO timeouts are OSErrors in canopen
            self._lost(now, str(exc))

    def _lost(self, now: float, reason: str) -> None:
        if self.state is LinkState.ALIVE:
            log.warning("base stopped: %s", reason)
        self.state, self.fault = LinkState.NOT_ALIVE, reason
        self.safety.on_link_lost(now)
        if now >= self._next_recovery:
            self._next_recovery = now + RECOVERY_PERIOD_S
            try:
                for drive in (self.left, self.right):
                    if drive.state == "FAULT":
                        drive.reset_fault()
                self._bring_up()
                self.recoveries += 1
            except (cia402.DriveError, OSError) as exc:
                self.fault = f"{reason}; recovery failed: {exc}"

    def run(self, stop: threading.Event) -> None:
        period = 1.0 / self.config.rate_hz
        last = time.monotonic()
        while not stop.wait(period):
            now = time.monotonic()
            self.step(now, min(now - last, 0.1))
            last = now
            self._publish_status(now)

    def _publish_status(self, now: float, force: bool = False) -> None:
        self.status.publish(now, self._status, force)

    def _status(self) -> BaseStatus:
        faults = self.safety.active_faults() + ([self.fault] if self.fault else [])
        counters = {**self.safety.counter_values(), "rejected_commands": self.intake.rejected,
                    "recoveries": self.recoveries}
        return BaseStatus(link=self.state, counters=counters, faults=tuple(faults),
                          estop_latched=self.safety.estop_latched)

    def shutdown(self) -> None:
        for drive in (self.left, self.right):
            try:
                drive.disable()
            except (cia402.DriveError, OSError) as exc:
                log.warning("could not disable wheel drive %d: %s", drive.config.node_id, exc)
        self.state = LinkState.DISCONNECTED
        self._publish_status(time.monotonic(), force=True)
        self.network.disconnect()
