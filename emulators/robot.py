"""The emulated robot for `ease drive` with an [emulator]-enabled config: the virtual Kobuki
and Dynamixel bus on the configured device paths (as pseudo-terminals behind symlinks), and a
generated clip where the camera's source is a file that does not exist yet. The drivers then
run against it exactly as against the hardware.

It takes its own config, not the drivers': the emulators sit beside the drivers, and the
command line (`ease drive`) says which devices to emulate where. Virtual CAN reaches only
within one process, so emulated CiA 402 drives run inside the base driver's own process instead
(`ease_cli/emulated_can.py`).
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from pathlib import Path

from emulators.camera_clip import write_clip
from emulators.emulator import EmulatedDevice
from emulators.virtual_dynamixel import VirtualDynamixelBus, servos_of
from emulators.virtual_kobuki import VirtualKobuki, VirtualKobukiConfig
from robot_core.description import ARMS

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CameraClip:
    path: Path
    width: int
    height: int
    fps: float


@dataclass(frozen=True)
class EmulatedRobotConfig:
    kobuki_link: Path | None = None  # the Kobuki's device path (a symlink to a pty)
    dynamixel_link: Path | None = None  # the servo bus's device path
    arm_model: str = "locobot_wx250s"
    clip: CameraClip | None = None  # written where it does not exist yet
    #: Servo ids left off the emulated bus (fault injection: a servo that does not answer).
    missing_servo_ids: tuple[int, ...] = ()


class EmulatedRobot:
    def __init__(self, config: EmulatedRobotConfig) -> None:
        self.devices: list[EmulatedDevice] = []
        if config.kobuki_link is not None:
            config.kobuki_link.parent.mkdir(parents=True, exist_ok=True)
            self.devices.append(VirtualKobuki(VirtualKobukiConfig(link=str(config.kobuki_link))))
        if config.dynamixel_link is not None:
            config.dynamixel_link.parent.mkdir(parents=True, exist_ok=True)
            servos = [s for s in servos_of(ARMS[config.arm_model])
                      if s.id not in config.missing_servo_ids]
            self.devices.append(VirtualDynamixelBus(servos, link=str(config.dynamixel_link)))
        clip = config.clip
        if clip is not None and not clip.path.exists():
            write_clip(clip.path, clip.width, clip.height, clip.fps)
        for device in self.devices:
            device.start()
        log.info("emulated robot up: %s", ", ".join(type(d).__name__ for d in self.devices) or "nothing")

    def run(self, stop: threading.Event) -> None:
        print("ready", flush=True)  # `ease drive` starts the drivers once this is printed
        stop.wait()

    def shutdown(self) -> None:
        for device in self.devices:
            device.stop()
