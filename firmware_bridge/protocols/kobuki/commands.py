"""Commands, host to robot: one typed value per sub-payload, each with `encode()`."""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass
from typing import ClassVar, Protocol

from firmware_bridge.protocols.kobuki.framing import frame, sub_payload


class Command(Protocol):
    ID: ClassVar[int]

    def data(self) -> bytes: ...


class MalformedCommand(ValueError):
    pass


def _fields(layout: str, data: bytes, name: str) -> tuple:
    if len(data) != struct.calcsize(layout):
        raise MalformedCommand(f"{name} needs {struct.calcsize(layout)} bytes, got {len(data)}")
    return struct.unpack(layout, data)


def _int16(name: str, value: int) -> int:
    if not -32768 <= value <= 32767:
        raise ValueError(f"{name} {value} does not fit in int16")
    return value


def _uint(name: str, value: int, bits: int) -> int:
    if not 0 <= value < (1 << bits):
        raise ValueError(f"{name} {value} does not fit in uint{bits}")
    return value


@dataclass(frozen=True)
class BaseControl:
    """Wheel motion: speed in mm/s and turn radius in mm (0 straight, 1 spin in place)."""

    ID: ClassVar[int] = 1
    speed: int
    radius: int

    @classmethod
    def decode(cls, data: bytes) -> BaseControl:
        return cls(*_fields("<hh", data, "Base Control"))

    def data(self) -> bytes:
        return struct.pack("<hh", _int16("speed", self.speed), _int16("radius", self.radius))


@dataclass(frozen=True)
class Sound:
    """A tone: `note` is 1 / (f * 0.00000275); see `Sound.from_frequency`."""

    ID: ClassVar[int] = 3
    note: int
    duration_ms: int

    @classmethod
    def from_frequency(cls, hertz: float, duration_ms: int) -> Sound:
        return cls(round(1.0 / (hertz * 0.00000275)), duration_ms)

    @classmethod
    def decode(cls, data: bytes) -> Sound:
        return cls(*_fields("<HB", data, "Sound"))

    def data(self) -> bytes:
        return struct.pack("<HB", _uint("note", self.note, 16), _uint("duration", self.duration_ms, 8))


class SoundSequenceId(enum.IntEnum):
    ON = 0
    OFF = 1
    RECHARGE = 2
    BUTTON = 3
    ERROR = 4
    CLEANING_START = 5
    CLEANING_END = 6


@dataclass(frozen=True)
class SoundSequence:
    ID: ClassVar[int] = 4
    sequence: SoundSequenceId

    @classmethod
    def decode(cls, data: bytes) -> SoundSequence:
        (value,) = _fields("<B", data, "Sound Sequence")
        try:
            return cls(SoundSequenceId(value))
        except ValueError:
            raise MalformedCommand(f"unknown sound sequence {value}") from None

    def data(self) -> bytes:
        return bytes([int(self.sequence)])


class ExtraFlag(enum.IntFlag):
    HARDWARE_VERSION = 0x01
    FIRMWARE_VERSION = 0x02
    UNIQUE_ID = 0x08


@dataclass(frozen=True)
class RequestExtra:
    ID: ClassVar[int] = 9
    flags: int

    @classmethod
    def decode(cls, data: bytes) -> RequestExtra:
        return cls(*_fields("<H", data, "Request Extra"))

    def data(self) -> bytes:
        return struct.pack("<H", _uint("flags", int(self.flags), 16))


class Gpio(enum.IntFlag):
    """General Purpose Output bits: digital outs, power rails and the two LEDs."""

    DOUT0 = 0x01
    DOUT1 = 0x02
    DOUT2 = 0x04
    DOUT3 = 0x08
    RAIL_3V3 = 0x10
    RAIL_5V = 0x20
    RAIL_12V_5A = 0x40
    RAIL_12V_1A5 = 0x80
    LED1_RED = 0x100
    LED1_GREEN = 0x200
    LED2_RED = 0x400
    LED2_GREEN = 0x800


#: The vendor driver's default output word: all power rails on, LEDs off.
GPIO_DEFAULT = Gpio.RAIL_3V3 | Gpio.RAIL_5V | Gpio.RAIL_12V_5A | Gpio.RAIL_12V_1A5


@dataclass(frozen=True)
class GeneralPurposeOutput:
    ID: ClassVar[int] = 12
    outputs: int = int(GPIO_DEFAULT)

    @classmethod
    def decode(cls, data: bytes) -> GeneralPurposeOutput:
        return cls(*_fields("<H", data, "General Purpose Output"))

    def data(self) -> bytes:
        return struct.pack("<H", _uint("outputs", int(self.outputs), 16))


@dataclass(frozen=True)
class SetControllerGain:
    """Wheel PID gains, each sent x1000; type 0 restores the factory gains, 1 sets user gains."""

    ID: ClassVar[int] = 13
    user: bool
    p: float
    i: float
    d: float

    @classmethod
    def decode(cls, data: bytes) -> SetControllerGain:
        kind, p, i, d = _fields("<BIII", data, "Set Controller Gain")
        return cls(bool(kind), p / 1000, i / 1000, d / 1000)

    def data(self) -> bytes:
        gains = [_uint(name, round(value * 1000), 32)
                 for name, value in (("P", self.p), ("I", self.i), ("D", self.d))]
        return struct.pack("<BIII", 1 if self.user else 0, *gains)


@dataclass(frozen=True)
class GetControllerGain:
    ID: ClassVar[int] = 14

    @classmethod
    def decode(cls, data: bytes) -> GetControllerGain:
        _fields("<B", data, "Get Controller Gain")
        return cls()

    def data(self) -> bytes:
        return b"\x00"


COMMANDS: tuple[type, ...] = (BaseControl, Sound, SoundSequence, RequestExtra,
                              GeneralPurposeOutput, SetControllerGain, GetControllerGain)


def encode(*commands: Command) -> bytes:
    """One packet carrying the given command sub-payloads."""
    if not commands:
        raise ValueError("a packet needs at least one sub-payload")
    return frame(b"".join(sub_payload(c.ID, c.data()) for c in commands))
