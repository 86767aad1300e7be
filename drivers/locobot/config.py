"""Driver configuration: dataclasses, loaded from the `ease drive` TOML file.

    [base]            type = "kobuki" (port, baud) or "canopen" (interface, channel, nodes, ...)
    [base.limits]     max_linear, max_angular, accel_linear, ..., watchdog_s
    [arm]             port, baud, model = "locobot_wx250s" | "locobot_wx200", rate_hz
    [camera]          source (index, device path or video file), width, height, fps, encoding
    [emulator]        enabled = true: `ease drive` also runs the emulated firmware on these paths

Every value is checked on load (`RULES` below: type, range, the device's limits); a bad one is a
ConfigError naming the file, the key, the value and what is allowed.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from firmware_bridge.bus.topics import CAMERA_FPS
from firmware_bridge.config_file import ConfigError, read_config
from firmware_bridge.links.serial import BAUD_RATES
from firmware_bridge.protocols.dynamixel.control_table import X_SERIES_BAUD_RATES
from robot_core.description import ARMS
from robot_core.differential_drive import KOBUKI_WHEELS
from robot_core.safety import LIMIT_RANGES, BaseLimits, Range, is_real

KOBUKI_UDEV_HINT = ("Install the Kobuki udev rule (docs/hardware.md) so that /dev/kobuki exists, "
                    "or set [base] port to the device.")
DYNAMIXEL_UDEV_HINT = ("Install the U2D2 udev rule (docs/hardware.md) so that /dev/ttyDXL exists, "
                       "or set [arm] port to the device.")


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
    #: The wheels' geometry; the LoCoBot's own (the Kobuki's) unless the config says otherwise.
    wheel_radius: float = KOBUKI_WHEELS.radius
    track: float = KOBUKI_WHEELS.track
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
    fps: float = CAMERA_FPS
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


# -- checking: every key of every table has a rule ----------------------------------------------
# A config is hostile input as much as a message is: an infinite watchdog, a zero deceleration or
# a NaN speed limit switches a safety rule off, and a wrong type or a zero rate ends a driver with
# a traceback (or, for the camera's grab thread, silently). So every value is checked on load
# against what the device can do (the Kobuki's and the X-series' documented limits) and refused
# with the file, the key, the value and what is allowed.


def _toml(value: object) -> str:
    """A value as the config file spells it (true, "fast", nan), for error messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return json.dumps(value) if isinstance(value, str) else repr(value)


class _Refused(Exception):
    """A value a rule does not take; the message says what it takes."""


class Rule(Protocol):
    def __call__(self, value: object) -> object:
        """The value to use (an int becomes a float where a float is wanted), or _Refused."""


@dataclass(frozen=True)
class Number:
    allowed: Range
    integer: bool = False

    def __call__(self, value: object) -> float | int:
        # A TOML int is fine for a float; a float (even 96.0) is not an integer.
        if is_real(value) and not (self.integer and isinstance(value, float)) and self.allowed.admits(value):
            return int(value) if self.integer else float(value)
        raise _Refused(f"{'an integer' if self.integer else 'a number'} {self.allowed}")


@dataclass(frozen=True)
class Choice:
    options: tuple[str | int, ...]
    why: str = ""

    def __call__(self, value: object) -> object:
        # The type too: True == 1, so `True in (1,)` holds.
        if not any(type(value) is type(option) and value == option for option in self.options):
            listed = ", ".join(_toml(option) for option in self.options)
            why = f" ({self.why})" if self.why else ""
            raise _Refused(f"{'one of ' if len(self.options) > 1 else ''}{listed}{why}")
        return value


@dataclass(frozen=True)
class Text:
    def __call__(self, value: object) -> str:
        if not (isinstance(value, str) and value):
            raise _Refused("a non-empty string")
        return value


@dataclass(frozen=True)
class Flag:
    def __call__(self, value: object) -> bool:
        if not isinstance(value, bool):
            raise _Refused("true or false")
        return value


CAMERA_INDEX = Number(Range(0, 2**31 - 1), integer=True)  # OpenCV takes a C int


@dataclass(frozen=True)
class CameraSource:
    """A device path or video file, or an OpenCV camera index."""

    def __call__(self, value: object) -> str | int:
        if isinstance(value, str) and value:
            return value
        try:
            return int(CAMERA_INDEX(value))
        except _Refused:
            raise _Refused(f"a device path or video file, or a camera index {CAMERA_INDEX.allowed}"
                           ) from None


@dataclass(frozen=True)
class Section:
    """A nested table, checked by its own rules."""

    cls: type


#: The rates an X-series servo can be set to (control table address 8: 9600 to 4.5M) that this
#: serial link can also set: termios has no 4500000.
DYNAMIXEL_BAUD_RATES = tuple(rate for rate in X_SERIES_BAUD_RATES if rate in BAUD_RATES)
RECONNECT_PERIOD = Number(Range(0.0, 60.0, "s", low_open=True))
#: A 4096x4096 rgb8 frame is 48 MiB, within the 64 MiB a camera/color message may carry.
IMAGE_SIDE = Number(Range(1, 4096, "pixels"), integer=True)
NODE_ID = Number(Range(1, 127, why="a CANopen node id"), integer=True)

RULES: dict[type, dict[str, Rule | Section]] = {
    BaseLimits: {name: Number(allowed) for name, allowed in LIMIT_RANGES.items()},
    KobukiBaseConfig: {
        "port": Text(),
        "baud": Choice((115200,), "the Kobuki's serial link"),
        "reconnect_period_s": RECONNECT_PERIOD,
        # Shorter than the 20 ms feedback period calls a healthy base dead between two packets;
        # much longer leaves a base without a link (it keeps its last command) unnoticed.
        "liveness_s": Number(Range(0.02, 1.0, "s", low_open=True, why="the base reports every 20 ms")),
        "limits": Section(BaseLimits),
    },
    CanopenBaseConfig: {
        "interface": Text(),  # python-can's name; the link refuses unknown ones by name
        "channel": Text(),
        "left_node": NODE_ID,
        "right_node": NODE_ID,
        "wheel_radius": Number(Range(0.0, 0.5, "m", low_open=True)),
        "track": Number(Range(0.0, 2.0, "m", low_open=True)),
        "counts_per_revolution": Number(Range(1, 2**31 - 1), integer=True),
        "left_inverted": Flag(),
        # The safety rules (watchdog, ramps) act once per cycle: at 10 Hz a stop comes within 0.1 s.
        "rate_hz": Number(Range(10.0, 1000.0, "Hz", why="the base's safety loop")),
        "limits": Section(BaseLimits),
    },
    ArmConfig: {
        "port": Text(),
        "baud": Choice(DYNAMIXEL_BAUD_RATES, "the X-series rates this serial link can set"),
        "model": Choice(tuple(ARMS)),
        "rate_hz": Number(Range(1.0, 1000.0, "Hz")),
        "latency_timer_ms": Number(Range(1.0, 255.0, "ms", why="the FTDI latency timer")),
    },
    CameraConfig: {
        "source": CameraSource(),
        "width": IMAGE_SIDE,
        "height": IMAGE_SIDE,
        "fps": Number(Range(1.0, 1000.0, "fps")),
        "encoding": Choice(("raw", "jpeg")),
        "jpeg_quality": Number(Range(1, 100), integer=True),
        "reconnect_period_s": RECONNECT_PERIOD,
        "loop": Flag(),
    },
    EmulatorConfig: {"enabled": Flag()},
}


def _table(value: object, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ConfigError(f"[{where}] must be a table, not {_toml(value)}")
    return value


def _build(cls: type, value: object, where: str) -> Any:
    """An instance of `cls` from a TOML table, every key checked by its rule."""
    rules = RULES[cls]
    table = _table(value, where)
    unknown = set(table) - set(rules)
    if unknown:
        raise ConfigError(f"unknown key(s) in [{where}]: {', '.join(sorted(unknown))}; "
                          f"known: {', '.join(sorted(rules))}")
    values: dict[str, Any] = {}
    for key, item in table.items():
        rule = rules[key]
        if isinstance(rule, Section):
            values[key] = _build(rule.cls, item, f"{where}.{key}")
            continue
        try:
            values[key] = rule(item)
        except _Refused as refused:
            raise ConfigError(f"[{where}] {key} = {_toml(item)}: must be {refused}") from None
    built = cls(**values)
    _check_together(built, where)
    return built


def _check_together(built: object, where: str) -> None:
    """The rules between keys of one table."""
    if isinstance(built, CanopenBaseConfig) and built.left_node == built.right_node:
        raise ConfigError(f"[{where}] left_node and right_node are both {built.left_node}: "
                          "each wheel needs a drive of its own")


def parse_drive_config(data: dict[str, Any], path: Path | None = None) -> DriveConfig:
    """The checked config, or a ConfigError naming the file (`path`, or the file `read_config`
    read `data` from), the key, the value and what is allowed."""
    path = path if path is not None else getattr(data, "path", None)
    try:
        return _parse(data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}" if path is not None else str(exc)) from None


def _parse(data: dict[str, Any]) -> DriveConfig:
    unknown = set(data) - {"base", "arm", "camera", "emulator", "bus"}
    if unknown:
        raise ConfigError(f"unknown section(s): {', '.join(sorted(unknown))}")
    base = None
    if "base" in data:
        table = dict(_table(data["base"], "base"))
        kind = table.pop("type", "kobuki")
        classes = {"kobuki": KobukiBaseConfig, "canopen": CanopenBaseConfig}
        if not isinstance(kind, str) or kind not in classes:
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
