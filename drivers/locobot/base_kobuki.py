"""The Kobuki base driver: serial feedback in, odometry and sensors out, safe commands back.

As the vendor driver does, a Base Control goes out after every feedback frame (50 Hz), and
nothing is sent while the base is not alive (no valid packet for 100 ms). What goes out is
always what `BaseSafety` allows. When the device vanishes the driver keeps trying to reopen it
and reports its state; after it comes back only a fresh command moves the base.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

from drivers.locobot.config import KOBUKI_UDEV_HINT, KobukiBaseConfig
from drivers.locobot.errors import DeviceRefused
from drivers.locobot.failsafe import send_kobuki_stop
from drivers.locobot.kobuki_odometry import KobukiOdometry
from firmware_bridge.bus.messages import (
    BaseSensors,
    BaseStatus,
    ChargerState,
    LeftRight,
    LinkState,
    Odometry,
)
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic
from firmware_bridge.links.serial import LinkLostError, SerialConfig, SerialLink, SerialLinkError
from firmware_bridge.protocols import kobuki as k
from robot_core.intake import BaseCommandIntake
from robot_core.safety import BaseSafety
from robot_core.sensors import contact_sides
from robot_core.status import StatusPublisher

log = logging.getLogger(__name__)

_CHARGER = {
    k.Charger.DISCHARGING: ChargerState.DISCHARGING,
    k.Charger.DOCKING_CHARGED: ChargerState.DOCKING_CHARGED,
    k.Charger.DOCKING_CHARGING: ChargerState.DOCKING_CHARGING,
    k.Charger.ADAPTER_CHARGED: ChargerState.ADAPTER_CHARGED,
    k.Charger.ADAPTER_CHARGING: ChargerState.ADAPTER_CHARGING,
}
REQUIRED_FIRMWARE_MAJOR = 1
HANDSHAKE_TIMEOUT_S = 1.5


class IncompatibleFirmwareError(DeviceRefused):
    pass


def sensors_message(basic: k.BasicSensorData, current: k.Current | None) -> BaseSensors:
    b, c, w = basic.bumper, basic.cliff, basic.wheel_drop
    charger = basic.charger_state
    return BaseSensors(
        bumper=contact_sides(b), cliff=contact_sides(c),
        wheel_drop=LeftRight(left=bool(w & 0x02), right=bool(w & 0x01)),
        buttons=(bool(basic.buttons & 0x01), bool(basic.buttons & 0x02), bool(basic.buttons & 0x04)),
        battery_voltage=basic.battery_voltage,
        battery_percent=basic.battery_percent,
        charger=_CHARGER.get(charger, ChargerState.UNKNOWN) if charger is not None else ChargerState.UNKNOWN,
        motor_current=current.amperes if current is not None else (0.0, 0.0),
        overcurrent=LeftRight(left=bool(basic.overcurrent & 0x01), right=bool(basic.overcurrent & 0x02)),
    )


@dataclass(frozen=True)
class KobukiIdentity:
    firmware: k.FirmwareVersion | None  # None: nothing answered
    hardware: str = ""
    unique_id: str = ""


def identify_kobuki(link: SerialLink, parser: k.Parser,
                    timeout: float = HANDSHAKE_TIMEOUT_S) -> KobukiIdentity:
    """Ask an open link's Kobuki for its versions and unique id (Request Extra), as the driver's
    handshake and `ease doctor` do; what came back within `timeout`."""
    flags = k.ExtraFlag.HARDWARE_VERSION | k.ExtraFlag.FIRMWARE_VERSION | k.ExtraFlag.UNIQUE_ID
    link.write(k.encode(k.RequestExtra(int(flags))))
    deadline = time.monotonic() + timeout
    firmware: k.FirmwareVersion | None = None
    hardware = unique_id = ""
    while firmware is None and time.monotonic() < deadline:
        for packet in parser.feed(link.read(timeout=0.05)):
            for item in packet:
                if isinstance(item, k.FirmwareVersion):
                    firmware = item
                elif isinstance(item, k.HardwareVersion):
                    hardware = str(item)
                elif isinstance(item, k.UniqueDeviceId):
                    unique_id = str(item)
    return KobukiIdentity(firmware, hardware, unique_id)


def firmware_problem(firmware: k.FirmwareVersion, port: str) -> str:
    """Why this firmware cannot be driven (the vendor driver's rule), or "" when it can."""
    if firmware.major == REQUIRED_FIRMWARE_MAJOR:
        return ""
    return (f"Kobuki firmware {firmware} on {port} is not supported: this driver "
            f"needs firmware {REQUIRED_FIRMWARE_MAJOR}.x (update the base's firmware)")


class KobukiBaseDriver:
    def __init__(self, node: Node, config: KobukiBaseConfig) -> None:
        self.node = node
        self.config = config
        self.link = SerialLink(SerialConfig(config.port, config.baud, udev_hint=KOBUKI_UDEV_HINT))
        self.safety = BaseSafety(config.limits)
        self.parser = k.Parser()
        self.odometry = KobukiOdometry()
        self.intake = BaseCommandIntake(node, self.safety)
        self._odometry_out = node.publisher(Topic.BASE_ODOMETRY)
        self._sensors_out = node.publisher(Topic.BASE_SENSORS)
        self.status = StatusPublisher(node, Topic.BASE_STATUS)
        self.state = LinkState.CONNECTING
        self.firmware_version = ""
        self.hardware_version = ""
        self.unique_id = ""
        self.reconnects = 0
        self.commands_sent = 0
        self._last_valid: float | None = None
        self._last_output_at: float | None = None
        self._next_connect = 0.0
        self._last_error = ""

    # -- connection -----------------------------------------------------------------------

    def connect(self, now: float) -> bool:
        try:
            self.link.open()
            self._handshake()
        except IncompatibleFirmwareError:
            self.link.close()
            raise
        except SerialLinkError as exc:
            if str(exc) != self._last_error:
                log.warning("%s; retrying every %.0f s", exc, self.config.reconnect_period_s)
                self._last_error = str(exc)
            self.link.close()
            self.state = LinkState.DISCONNECTED
            self._next_connect = now + self.config.reconnect_period_s
            return False
        if self._last_error:
            self.reconnects += 1
            log.info("Kobuki on %s is back", self.config.port)
        self._last_error = ""
        self.state = LinkState.NOT_ALIVE
        return True

    def _handshake(self) -> None:
        """Ask for versions and unique id; refuse firmware the vendor driver would refuse."""
        identity = identify_kobuki(self.link, self.parser)
        if identity.firmware is None:
            raise SerialLinkError(f"no answer from a Kobuki on {self.config.port} "
                                  "(is it switched on, and is this the right port?)")
        self.firmware_version = str(identity.firmware)
        self.hardware_version, self.unique_id = identity.hardware, identity.unique_id
        problem = firmware_problem(identity.firmware, self.config.port)
        if problem:
            raise IncompatibleFirmwareError(problem)
        log.info("Kobuki firmware %s, hardware %s, id %s",
                 identity.firmware, self.hardware_version, self.unique_id)

    # -- the loop -------------------------------------------------------------------------

    def run(self, stop: threading.Event) -> None:
        while not stop.is_set():
            self.step(time.monotonic())

    def step(self, now: float) -> None:
        self.intake.take(now)
        if not self.link.is_open:
            if now >= self._next_connect:
                self.connect(now)
            else:
                time.sleep(min(0.05, self._next_connect - now))
            self._publish_status(now)
            return
        try:
            data = self.link.read(timeout=0.02)
            for packet in self.parser.feed(data):
                self._on_feedback(packet, time.monotonic())
        except LinkLostError as exc:
            log.warning("%s; the base is stopped and the driver will reconnect", exc)
            self._last_error = str(exc)
            self.safety.on_link_lost(now)
            self.state = LinkState.DISCONNECTED
            self._next_connect = now + self.config.reconnect_period_s
        if self._last_valid is not None and now - self._last_valid > self.config.liveness_s:
            self.state = LinkState.NOT_ALIVE if self.link.is_open else LinkState.DISCONNECTED
        self._publish_status(now)

    def _on_feedback(self, packet: list, now: float) -> None:
        basic = next((i for i in packet if isinstance(i, k.BasicSensorData)), None)
        if basic is None:
            return
        inertial = next((i for i in packet if isinstance(i, k.Inertial)), None)
        current = next((i for i in packet if isinstance(i, k.Current)), None)
        self._last_valid = now
        self.state = LinkState.ALIVE
        pose = self.odometry.update(basic, inertial.angle_rad if inertial else None)
        self._odometry_out.publish(Odometry(x=pose.x, y=pose.y, theta=pose.theta,
                                            linear_x=pose.linear, angular_z=pose.angular))
        sensors = sensors_message(basic, current)
        self._sensors_out.publish(sensors)
        self.safety.on_sensors(bumper=bool(basic.bumper), cliff=bool(basic.cliff),
                               wheel_drop=bool(basic.wheel_drop), now=now)
        dt = now - self._last_output_at if self._last_output_at is not None else 0.02
        self._last_output_at = now
        out = self.safety.output(now, min(dt, 0.1))
        self.link.write(k.encode(k.BaseControl(*k.velocity_to_speed_radius(out.linear, out.angular))))
        self.commands_sent += 1

    def _publish_status(self, now: float, force: bool = False) -> None:
        self.status.publish(now, self._status, force)

    def _status(self) -> BaseStatus:
        faults = self.safety.active_faults()
        if self.state is not LinkState.ALIVE:
            faults.append(self._last_error or f"base link {self.state.value}")
        counters = {**self.parser.stats.as_dict(), **self.safety.counter_values(),
                    "rejected_commands": self.intake.rejected, "reconnects": self.reconnects,
                    "commands_sent": self.commands_sent}
        return BaseStatus(link=self.state, firmware_version=self.firmware_version,
                          hardware_version=self.hardware_version, counters=counters, faults=tuple(faults),
                          estop_latched=self.safety.estop_latched)

    def shutdown(self) -> None:
        """Stop the base (a few zero commands, in case one is lost) and let go of the port."""
        if self.link.is_open:
            try:
                send_kobuki_stop(self.link)
            except SerialLinkError:
                pass
        self.state = LinkState.DISCONNECTED
        self._publish_status(time.monotonic(), force=True)
        self.link.close()
