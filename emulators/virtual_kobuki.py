"""A virtual Kobuki on a pseudo-terminal: the firmware's side of the serial protocol.

Streams Basic Sensor Data, Inertial, Cliff and Current every 20 ms with wrapping timestamps
and encoders; answers Request Extra with hardware and firmware version and unique id (in the
next feedback packet, as the robot does); applies Base Control, GPIO/LED, sound and gain
commands. Like the real firmware (as far as anyone has verified), it keeps executing the last
Base Control when commands stop: stopping is the driver's job.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from emulators.emulator import EmulatedDevice
from emulators.kobuki_body import KinematicKobuki, KobukiBody, KobukiReadings
from emulators.pty import PseudoTerminal
from firmware_bridge.protocols import kobuki as k
from firmware_bridge.protocols.kobuki.framing import frame, sub_payload
from firmware_bridge.protocols.kobuki.kinematics import RADIANS_PER_TICK
from robot_core.differential_drive import KOBUKI_WHEELS


@dataclass
class VirtualKobukiConfig:
    link: str | Path | None = None  # a stable device path (symlink), like /dev/kobuki
    period_s: float = 0.02
    hardware_version: tuple[int, int, int] = (1, 0, 4)  # major, minor, patch
    firmware_version: tuple[int, int, int] = (1, 2, 0)
    unique_id: tuple[int, int, int] = (0x4B4F4255, 0x4B490001, 0x00C0FFEE)
    start_timestamp_ms: int = 65_000  # near the wrap, so drivers meet it early
    start_encoder_ticks: int = 65_300


@dataclass
class KobukiFirmwareState:
    """What the host has told the robot, for tests and the twin to look at."""

    base_control: k.BaseControl = field(default_factory=lambda: k.BaseControl(0, 0))
    gpio: int = int(k.commands.GPIO_DEFAULT)
    sounds: list[object] = field(default_factory=list)
    gains: k.ControllerInfo = field(default_factory=lambda: k.ControllerInfo(False, 100.0, 0.1, 2.0))
    commands_received: int = 0
    base_controls_received: int = 0
    #: (monotonic time, command) of the latest Base Controls, for tests and benchmarks.
    base_control_log: deque[tuple[float, k.BaseControl]] = field(default_factory=lambda: deque(maxlen=2000))


def _wrap16(value: float) -> int:
    return int(math.floor(value)) & 0xFFFF


def _centideg(angle_rad: float) -> int:
    value = round(math.degrees(math.atan2(math.sin(angle_rad), math.cos(angle_rad))) * 100)
    return max(-32768, min(32767, value))


class VirtualKobuki(EmulatedDevice):
    THREAD_NAME = "virtual-kobuki"

    def __init__(self, config: VirtualKobukiConfig | None = None, body: KobukiBody | None = None) -> None:
        super().__init__()
        self.config = config or VirtualKobukiConfig()
        self.body: KobukiBody = body or KinematicKobuki()
        self.state = KobukiFirmwareState()
        self.pty = PseudoTerminal(self.config.link)
        self._parser = k.CommandParser()
        self._pending_extra = 0
        self._lock = threading.Lock()
        self._elapsed_ms = 0.0
        self.frames_sent = 0
        #: Fault injection: while set, the robot goes silent (a hung firmware).
        self.silent = threading.Event()
        #: Fault injection: bytes written onto the line before the next feedback frame (noise).
        self._noise: queue.SimpleQueue[bytes] = queue.SimpleQueue()

    def inject_noise(self, data: bytes) -> None:
        """Put `data` on the line just before the next feedback frame, as electrical noise or a
        half-sent frame would."""
        self._noise.put(data)

    @property
    def path(self) -> str:
        return self.pty.path

    def _shutdown(self) -> None:
        self.pty.close()

    def _run(self) -> None:
        next_tick = time.monotonic()
        while not self._stop.is_set():
            self._handle_commands(self.pty.read(timeout=0.0))
            readings = self.body.advance(self.config.period_s)
            self._elapsed_ms += self.config.period_s * 1000.0
            while not self._noise.empty():
                self.pty.write(self._noise.get_nowait())
            if not self.silent.is_set():
                self.pty.write(self._feedback_packet(readings))
                self.frames_sent += 1
            next_tick += self.config.period_s
            # Until the next frame, take commands as they arrive, as the firmware does.
            while (delay := next_tick - time.monotonic()) > 0 and not self._stop.is_set():
                self._handle_commands(self.pty.read(timeout=min(delay, 0.005)))
            if delay < -self.config.period_s:
                next_tick = time.monotonic()  # fell behind: do not try to catch up in a burst

    def _handle_commands(self, data: bytes) -> None:
        if not data:
            return
        for packet in self._parser.feed(data):
            for command in packet:
                self._apply(command)

    def _apply(self, command: object) -> None:
        with self._lock:
            self.state.commands_received += 1
            if isinstance(command, k.BaseControl):
                self.state.base_control = command
                self.state.base_controls_received += 1
                self.state.base_control_log.append((time.monotonic(), command))
                # What the firmware does with Base Control: the arc's body velocity, on its wheels.
                linear, angular = k.speed_radius_to_velocity(command.speed, command.radius)
                self.body.set_wheel_speeds(*KOBUKI_WHEELS.rim_speeds(linear, angular))
            elif isinstance(command, k.RequestExtra):
                self._pending_extra |= command.flags
            elif isinstance(command, k.GeneralPurposeOutput):
                self.state.gpio = command.outputs
            elif isinstance(command, (k.Sound, k.SoundSequence)):
                self.state.sounds.append(command)
            elif isinstance(command, k.SetControllerGain):
                self.state.gains = (k.ControllerInfo(command.user, command.p, command.i, command.d)
                                    if command.user else k.ControllerInfo(False, 100.0, 0.1, 2.0))
            elif isinstance(command, k.GetControllerGain):
                self._pending_extra |= 0x1_0000  # our own marker: send Controller Info next

    def _feedback_packet(self, r: KobukiReadings) -> bytes:
        c = self.config
        basic = k.BasicSensorData(
            timestamp_ms=_wrap16(c.start_timestamp_ms + self._elapsed_ms),
            bumper=r.bumper, wheel_drop=r.wheel_drop, cliff=r.cliff,
            left_encoder=_wrap16(c.start_encoder_ticks + r.left_wheel_rad / RADIANS_PER_TICK),
            right_encoder=_wrap16(c.start_encoder_ticks + r.right_wheel_rad / RADIANS_PER_TICK),
            left_pwm=0, right_pwm=0, buttons=0, charger=r.charger,
            battery_decivolts=max(0, min(255, round(r.battery_v * 10))), overcurrent=0,
        )
        items: list[object] = [
            basic,
            k.Inertial(_centideg(r.heading_rad), max(-32768, min(32767, round(
                math.degrees(r.angular_rate_rad_s) * 100)))),
            k.CliffSensors(*(200 if r.cliff & bit else 2000 for bit in (0x01, 0x02, 0x04))),
            k.Current(min(255, round(r.left_current_a * 100)), min(255, round(r.right_current_a * 100))),
        ]
        with self._lock:
            extra, self._pending_extra = self._pending_extra, 0
        if extra & k.ExtraFlag.HARDWARE_VERSION:
            major, minor, patch = c.hardware_version
            items.append(k.HardwareVersion(patch, minor, major))
        if extra & k.ExtraFlag.FIRMWARE_VERSION:
            major, minor, patch = c.firmware_version
            items.append(k.FirmwareVersion(patch, minor, major))
        if extra & k.ExtraFlag.UNIQUE_ID:
            items.append(k.UniqueDeviceId(*c.unique_id))
        if extra & 0x1_0000:
            items.append(self.state.gains)
        return frame(b"".join(sub_payload(i.ID, i.data()) for i in items))  # type: ignore[attr-defined]
