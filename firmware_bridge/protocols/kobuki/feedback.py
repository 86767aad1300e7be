"""Feedback, robot to host: one typed value per sub-payload, with `decode` and `data()`.

Both directions exist for every type so the virtual Kobuki can speak the same bytes the real
one does, and so property tests can check encode-then-parse.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass
from typing import ClassVar

# Units from the reference (kobuki_core).
BATTERY_CAPACITY_V = 16.5
BATTERY_LOW_V = 14.0
BATTERY_DANGEROUS_V = 13.2


class MalformedSubPayload(ValueError):
    """A known sub-payload whose length or content does not fit its layout."""


def _unpack(layout: struct.Struct, data: bytes, name: str) -> tuple:
    if len(data) != layout.size:
        raise MalformedSubPayload(f"{name} needs {layout.size} bytes, got {len(data)}")
    return layout.unpack(data)


class Charger(enum.IntEnum):
    DISCHARGING = 0
    DOCKING_CHARGED = 2
    DOCKING_CHARGING = 6
    ADAPTER_CHARGED = 18
    ADAPTER_CHARGING = 22


@dataclass(frozen=True)
class BasicSensorData:
    ID: ClassVar[int] = 1
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<HBBBHHbbBBBB")

    timestamp_ms: int  # wraps at 65536
    bumper: int  # 0x01 right, 0x02 centre, 0x04 left
    wheel_drop: int  # 0x01 right, 0x02 left
    cliff: int  # 0x01 right, 0x02 centre, 0x04 left
    left_encoder: int  # ticks, wraps at 65536, forward increases
    right_encoder: int
    left_pwm: int
    right_pwm: int
    buttons: int  # 0x01 B0, 0x02 B1, 0x04 B2
    charger: int
    battery_decivolts: int
    overcurrent: int  # 0x01 left, 0x02 right

    @classmethod
    def decode(cls, data: bytes) -> BasicSensorData:
        return cls(*_unpack(cls._LAYOUT, data, "Basic Sensor Data"))

    def data(self) -> bytes:
        return self._LAYOUT.pack(self.timestamp_ms, self.bumper, self.wheel_drop, self.cliff,
                                 self.left_encoder, self.right_encoder, self.left_pwm,
                                 self.right_pwm, self.buttons, self.charger,
                                 self.battery_decivolts, self.overcurrent)

    @property
    def battery_voltage(self) -> float:
        return self.battery_decivolts / 10.0

    @property
    def battery_percent(self) -> float:
        """Linear between the vendor's 'dangerous' and 'capacity' voltages, clamped."""
        span = BATTERY_CAPACITY_V - BATTERY_DANGEROUS_V
        return max(0.0, min(100.0, 100.0 * (self.battery_voltage - BATTERY_DANGEROUS_V) / span))

    @property
    def charger_state(self) -> Charger | None:
        try:
            return Charger(self.charger)
        except ValueError:
            return None


@dataclass(frozen=True)
class DockingIR:
    ID: ClassVar[int] = 3
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<BBB")
    right: int
    central: int
    left: int

    @classmethod
    def decode(cls, data: bytes) -> DockingIR:
        return cls(*_unpack(cls._LAYOUT, data, "Docking IR"))

    def data(self) -> bytes:
        return self._LAYOUT.pack(self.right, self.central, self.left)


@dataclass(frozen=True)
class Inertial:
    ID: ClassVar[int] = 4
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<hh3x")
    angle_centideg: int
    angle_rate_centideg_s: int

    @classmethod
    def decode(cls, data: bytes) -> Inertial:
        return cls(*_unpack(cls._LAYOUT, data, "Inertial"))

    def data(self) -> bytes:
        return self._LAYOUT.pack(self.angle_centideg, self.angle_rate_centideg_s)

    @property
    def angle_rad(self) -> float:
        return math.radians(self.angle_centideg / 100.0)


@dataclass(frozen=True)
class CliffSensors:
    ID: ClassVar[int] = 5
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<HHH")
    right: int  # ADC 0..4095
    central: int
    left: int

    @classmethod
    def decode(cls, data: bytes) -> CliffSensors:
        return cls(*_unpack(cls._LAYOUT, data, "Cliff"))

    def data(self) -> bytes:
        return self._LAYOUT.pack(self.right, self.central, self.left)


@dataclass(frozen=True)
class Current:
    ID: ClassVar[int] = 6
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<BB")
    left_10ma: int
    right_10ma: int

    @classmethod
    def decode(cls, data: bytes) -> Current:
        return cls(*_unpack(cls._LAYOUT, data, "Current"))

    def data(self) -> bytes:
        return self._LAYOUT.pack(self.left_10ma, self.right_10ma)

    @property
    def amperes(self) -> tuple[float, float]:
        return self.left_10ma / 100.0, self.right_10ma / 100.0


@dataclass(frozen=True)
class _Version:
    """patch, minor, major (and a zero byte); old firmware sends 2 bytes (UNVERIFIED layout:
    taken as minor, major, patch 0)."""

    ID: ClassVar[int]
    patch: int
    minor: int
    major: int

    @classmethod
    def decode(cls, data: bytes):  # type: ignore[no-untyped-def]
        if len(data) == 4:
            return cls(data[0], data[1], data[2])
        if len(data) == 2:
            return cls(0, data[0], data[1])
        raise MalformedSubPayload(f"a version needs 4 (or 2) bytes, got {len(data)}")

    def data(self) -> bytes:
        return bytes([self.patch, self.minor, self.major, 0])

    def __str__(self) -> str:
        return f"{self.major}.{self.minor}.{self.patch}"


@dataclass(frozen=True)
class HardwareVersion(_Version):
    ID: ClassVar[int] = 10


@dataclass(frozen=True)
class FirmwareVersion(_Version):
    ID: ClassVar[int] = 11


@dataclass(frozen=True)
class RawGyro:
    """Raw 3-axis gyro samples since the last frame (0.00875 deg/s per digit)."""

    ID: ClassVar[int] = 13
    frame_id: int
    samples: tuple[tuple[int, int, int], ...]  # uint16 x, y, z as sent

    @classmethod
    def decode(cls, data: bytes) -> RawGyro:
        if len(data) < 2 or (len(data) - 2) % 6:
            raise MalformedSubPayload(f"Raw gyro needs 2 + 6N bytes, got {len(data)}")
        frame_id, length = data[0], data[1]
        # The length byte counts uint16 values (3 per sample), not bytes.
        if 2 * length != len(data) - 2 or length % 3:
            raise MalformedSubPayload(
                f"Raw gyro length byte {length} does not match {len(data) - 2} data bytes")
        values = struct.unpack(f"<{length}H", data[2:])
        return cls(frame_id, tuple(tuple(values[i:i + 3]) for i in range(0, length, 3)))  # type: ignore[misc]

    def data(self) -> bytes:
        flat = [v for sample in self.samples for v in sample]
        return bytes([self.frame_id, len(flat)]) + struct.pack(f"<{len(flat)}H", *flat)


@dataclass(frozen=True)
class GeneralPurposeInput:
    ID: ClassVar[int] = 16
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<H4H6x")
    digital: int
    analog: tuple[int, int, int, int]

    @classmethod
    def decode(cls, data: bytes) -> GeneralPurposeInput:
        values = _unpack(cls._LAYOUT, data, "General Purpose Input")
        return cls(values[0], tuple(values[1:5]))  # type: ignore[arg-type]

    def data(self) -> bytes:
        return self._LAYOUT.pack(self.digital, *self.analog)


@dataclass(frozen=True)
class UniqueDeviceId:
    ID: ClassVar[int] = 19
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<III")
    udid0: int
    udid1: int
    udid2: int

    @classmethod
    def decode(cls, data: bytes) -> UniqueDeviceId:
        return cls(*_unpack(cls._LAYOUT, data, "Unique Device ID"))

    def data(self) -> bytes:
        return self._LAYOUT.pack(self.udid0, self.udid1, self.udid2)

    def __str__(self) -> str:
        return f"{self.udid0:08x}-{self.udid1:08x}-{self.udid2:08x}"


@dataclass(frozen=True)
class ControllerInfo:
    ID: ClassVar[int] = 21
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<BIII")
    user: bool
    p: float
    i: float
    d: float

    @classmethod
    def decode(cls, data: bytes) -> ControllerInfo:
        kind, p, i, d = _unpack(cls._LAYOUT, data, "Controller Info")
        return cls(bool(kind), p / 1000, i / 1000, d / 1000)

    def data(self) -> bytes:
        return self._LAYOUT.pack(1 if self.user else 0, round(self.p * 1000),
                                 round(self.i * 1000), round(self.d * 1000))


FEEDBACK: tuple[type, ...] = (BasicSensorData, DockingIR, Inertial, CliffSensors, Current,
                              HardwareVersion, FirmwareVersion, RawGyro, GeneralPurposeInput,
                              UniqueDeviceId, ControllerInfo)
