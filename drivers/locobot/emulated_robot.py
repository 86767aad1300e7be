"""The emulated robot for `ease drive` with an [emulator]-enabled config: the virtual Kobuki
and Dynamixel bus on the configured device paths (as pseudo-terminals behind symlinks), and a
generated clip where the camera's source is a file that does not exist yet. The drivers then
run against it exactly as against the hardware.

Virtual CAN reaches only within one process, so emulated CiA 402 drives run inside the base
driver's own process instead (see `run.py`).
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path

from drivers.locobot.config import CameraConfig, DriveConfig, KobukiBaseConfig
from drivers.locobot.robots import MODELS
from sim_twin.firmware.camera_clip import write_clip
from sim_twin.firmware.emulator import EmulatedDevice
from sim_twin.firmware.virtual_dynamixel import VirtualDynamixelBus, servos_of
from sim_twin.firmware.virtual_kobuki import VirtualKobuki, VirtualKobukiConfig

log = logging.getLogger(__name__)


class EmulatedRobot:
    def __init__(self, config: DriveConfig) -> None:
        self.devices: list[EmulatedDevice] = []
        if isinstance(config.base, KobukiBaseConfig):
            Path(config.base.port).parent.mkdir(parents=True, exist_ok=True)
            self.devices.append(VirtualKobuki(VirtualKobukiConfig(link=config.base.port)))
        if config.arm is not None:
            Path(config.arm.port).parent.mkdir(parents=True, exist_ok=True)
            servos = servos_of(MODELS[config.arm.model])
            self.devices.append(VirtualDynamixelBus(servos, link=config.arm.port))
        camera: CameraConfig | None = config.camera
        if camera is not None and isinstance(camera.source, str) and not camera.source.startswith("/dev/"):
            if not Path(camera.source).exists():
                write_clip(Path(camera.source), camera.width, camera.height, camera.fps)
        for device in self.devices:
            device.start()
        log.info("emulated robot up: %s", ", ".join(type(d).__name__ for d in self.devices) or "nothing")

    def run(self, stop: threading.Event) -> None:
        print("ready", flush=True)  # `ease drive` starts the drivers once this is printed
        stop.wait()

    def shutdown(self) -> None:
        for device in self.devices:
            device.stop()
