"""Driver configuration: dataclasses, loaded from the `ease drive` TOML file.

    [base]            type = "kobuki" (port, baud) or "canopen" (interface, channel, nodes, ...)
    [base.limits]     max_linear, max_angular, accel_linear, ..., watchdog_s
    [arm]             port, baud, model = "locobot_wx250s" | "locobot_wx200", rate_hz
    [camera]          source (index, device path or video file), width, height, fps, encoding
    [emulator]        enabled = true: `ease drive` also runs the emulated firmware on these paths
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drivers.locobot.safety import BaseLimits

KOBUKI_UDEV_HINT = ("Install the Kobuki udev rule (docs/hardware.md) so that /dev/kobuki exists, "
                    "or set [base] port to the device.")
DYNAMIXEL_UDEV_HINT = ("Install the U2D2 udev rule (docs/hardware.md) so that /dev/ttyDXL exists, "
                       "or set [arm] port to the device.")


class ConfigError(ValueError):
    """A config file that cannot be used, with what to change."""


@dataclass(frozen=True)
class KobukiBaseConfig:
    port: str = "/dev/kobuki"
    baud: int = 115200
    #: Retry opening a vanished device this often (the vendor driver: 5 s).
    reconnect_period_s: float = 2.0
    #: No valid packet for this long means the base is not alive (the vendor's rule).
    liveness_s: float = 0.1
    limits: BaseLimits = field(default_factory=BaseLimits)


@dataclass(frozen=True)
class CanopenBaseConfig:
    interface: str = "socketcan"
    channel: str = "can0"
    left_node: int = 1
    right_node: int = 2
    wheel_radius: float = 0.035
    track: float = 0.23
    counts_per_revolution: int = 4096
    #: The left wheel's drive turns the other way for forward motion (mirror-mounted motors).
    left_inverted: bool = True
    rate_hz: float = 50.0
    limits: BaseLimits = field(default_factory=BaseLimits)


@dataclass(frozen=True)
class ArmConfig:
    port: str = "/dev/ttyDXL"
    baud: int = 1_000_000
    model: str = "locobot_wx250s"
    rate_hz: float = 100.0
    #: USB latency timer of the adapter in ms (1 with the udev rule; the vendor assumes 16).
    latency_timer_ms: float = 1.0


@dataclass(frozen=True)
class CameraConfig:
    source: str | int = 0
    width: int = 640
    height: int = 480
    fps: float = 30.0
    #: "raw" publishes camera/color (foxglove.RawImage); "jpeg" publishes camera/color_jpeg.
    encoding: str = "raw"
    jpeg_quality: int = 80
    reconnect_period_s: float = 2.0
    #: A video file loops instead of ending (for tests and demos).
    loop: bool = True


@dataclass(frozen=True)
class EmulatorConfig:
    enabled: bool = False


@dataclass(frozen=True)
class DriveConfig:
    base: KobukiBaseConfig | CanopenBaseConfig | None = None
    arm: ArmConfig | None = None
    camera: CameraConfig | None = None
    emulator: EmulatorConfig = field(default_factory=EmulatorConfig)


def _build(cls: type, table: dict[str, Any], where: str) -> Any:
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(table) - set(known)
    if unknown:
        raise ConfigError(f"unknown key(s) in [{where}]: {', '.join(sorted(unknown))}; "
                          f"known: {', '.join(sorted(known))}")
    values = dict(table)
    if "limits" in values:
        values["limits"] = _build(BaseLimits, values["limits"], f"{where}.limits")
    try:
        return cls(**values)
    except TypeError as exc:
        raise ConfigError(f"[{where}]: {exc}") from None


def parse_drive_config(data: dict[str, Any]) -> DriveConfig:
    unknown = set(data) - {"base", "arm", "camera", "emulator", "bus"}
    if unknown:
        raise ConfigError(f"unknown section(s): {', '.join(sorted(unknown))}")
    base = None
    if "base" in data:
        table = dict(data["base"])
        kind = table.pop("type", "kobuki")
        classes = {"kobuki": KobukiBaseConfig, "canopen": CanopenBaseConfig}
        if kind not in classes:
            raise ConfigError(f"[base] type must be 'kobuki' or 'canopen', not {kind!r}")
        base = _build(classes[kind], table, "base")
    return DriveConfig(
        base=base,
        arm=_build(ArmConfig, data["arm"], "arm") if "arm" in data else None,
        camera=_build(CameraConfig, data["camera"], "camera") if "camera" in data else None,
        emulator=_build(EmulatorConfig, data.get("emulator", {}), "emulator"),
    )


def load_drive_config(path: Path) -> DriveConfig:
    return parse_drive_config(read_config(path))


def read_config(path: Path) -> dict[str, Any]:
    """The TOML file's tables, or a ConfigError naming the file."""
    try:
        with path.open("rb") as file:
            return tomllib.load(file)
    except FileNotFoundError:
        raise ConfigError(f"config file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {path} is not valid TOML: {exc}") from None
