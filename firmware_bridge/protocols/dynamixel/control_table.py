"""X-series control tables (XL430-W250, XM430-W350, 2XL430-W250) and unit conversions.

Addresses below 64 are EEPROM (writable only with torque off); from 64 on, RAM. The emulator
uses `default` and the limits to behave like a servo; the drivers use the names and units.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass

EEPROM_END = 64
TICKS_PER_REVOLUTION = 4096
CENTRE_TICKS = 2048
RPM_PER_VELOCITY_UNIT = 0.229

# Bus Watchdog (98), from the ROBOTIS e-manual (X-series control table, "Bus Watchdog"): with
# torque on, a servo that receives no instruction packet for value x 20 ms stops, sets the item
# to -1 and takes no new goal (a write gets Data Range Error) until the item is written 0; 1..127
# arms it, 0 disarms it and clears the error. Available from firmware v38.
BUS_WATCHDOG_UNIT_S = 0.020
BUS_WATCHDOG_MAX_UNITS = 127
BUS_WATCHDOG_EXPIRED = -1
#: The goal items that are read-only while the watchdog's error stands.
WATCHDOG_LOCKED_GOALS = frozenset({"goal_pwm", "goal_current", "goal_velocity", "goal_position"})


class Access(enum.Enum):
    R = "r"
    RW = "rw"


@dataclass(frozen=True)
class Item:
    name: str
    address: int
    size: int
    access: Access = Access.RW
    default: int = 0
    signed: bool = False
    minimum: int | None = None
    maximum: int | None = None

    @property
    def eeprom(self) -> bool:
        return self.address < EEPROM_END

    def encode(self, value: int) -> bytes:
        return value.to_bytes(self.size, "little", signed=self.signed)

    def decode(self, data: bytes) -> int:
        return int.from_bytes(data[: self.size], "little", signed=self.signed)


#: The X series' Baud Rate item (address 8): the rate of each value, in order.
X_SERIES_BAUD_RATES = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000)


class ServoModel(enum.IntEnum):
    XM430_W350 = 1020
    XL430_W250 = 1060
    XL430_2_W250 = 1090  # the 2XL430-W250: two axes, two ids, one housing


def _common(model: ServoModel) -> list[Item]:
    xm = model is ServoModel.XM430_W350
    R, RW = Access.R, Access.RW
    items = [
        Item("model_number", 0, 2, R, int(model)),
        Item("model_information", 2, 4, R),
        Item("firmware_version", 6, 1, R, 46),
        Item("id", 7, 1, RW, 1, maximum=252),
        Item("baud_rate", 8, 1, RW, 3, maximum=7),
        Item("return_delay_time", 9, 1, RW, 0, maximum=254),
        Item("drive_mode", 10, 1, RW, 0, maximum=13),
        Item("operating_mode", 11, 1, RW, 3, maximum=16),
        Item("secondary_id", 12, 1, RW, 255, maximum=255),
        Item("protocol_type", 13, 1, RW, 2, minimum=1, maximum=2),
        Item("homing_offset", 20, 4, RW, 0, signed=True, minimum=-1044479, maximum=1044479),
        Item("moving_threshold", 24, 4, RW, 10, maximum=1023),
        Item("temperature_limit", 31, 1, RW, 80 if xm else 72, maximum=100),
        Item("max_voltage_limit", 32, 2, RW, 160 if xm else 140, minimum=60, maximum=160),
        Item("min_voltage_limit", 34, 2, RW, 95 if xm else 60, minimum=60, maximum=160),
        Item("pwm_limit", 36, 2, RW, 885, maximum=885),
        Item("velocity_limit", 44, 4, RW, 200 if xm else 265, maximum=1023),
        Item("max_position_limit", 48, 4, RW, 4095, maximum=4095),
        Item("min_position_limit", 52, 4, RW, 0, maximum=4095),
        Item("startup_configuration", 60, 1, RW, 0, maximum=3),
        Item("shutdown", 63, 1, RW, 52),
        Item("torque_enable", 64, 1, RW, 0, maximum=1),
        Item("led", 65, 1, RW, 0, maximum=1),
        Item("status_return_level", 68, 1, RW, 2, maximum=2),
        Item("registered_instruction", 69, 1, R),
        Item("hardware_error_status", 70, 1, R),
        Item("velocity_i_gain", 76, 2, RW, 1920, maximum=16383),
        Item("velocity_p_gain", 78, 2, RW, 100, maximum=16383),
        Item("position_d_gain", 80, 2, RW, 0, maximum=16383),
        Item("position_i_gain", 82, 2, RW, 0, maximum=16383),
        Item("position_p_gain", 84, 2, RW, 800 if xm else 640, maximum=16383),
        Item("feedforward_2nd_gain", 88, 2, RW, 0, maximum=16383),
        Item("feedforward_1st_gain", 90, 2, RW, 0, maximum=16383),
        # Signed: the servo sets -1 when the watchdog ran out; a host may write 0..127 only.
        Item("bus_watchdog", 98, 1, RW, 0, signed=True, minimum=0, maximum=127),
        Item("goal_pwm", 100, 2, RW, 0, signed=True, minimum=-885, maximum=885),
        Item("goal_velocity", 104, 4, RW, 0, signed=True, minimum=-1023, maximum=1023),
        Item("profile_acceleration", 108, 4, RW, 0, maximum=32767),
        Item("profile_velocity", 112, 4, RW, 0, maximum=32767),
        Item("goal_position", 116, 4, RW, 2048, signed=True, minimum=-1048575, maximum=1048575),
        Item("realtime_tick", 120, 2, R),
        Item("moving", 122, 1, R),
        Item("moving_status", 123, 1, R),
        Item("present_pwm", 124, 2, R, signed=True),
        Item("present_current" if xm else "present_load", 126, 2, R, signed=True),
        Item("present_velocity", 128, 4, R, signed=True),
        Item("present_position", 132, 4, R, 2048, signed=True),
        Item("velocity_trajectory", 136, 4, R, signed=True),
        Item("position_trajectory", 140, 4, R, signed=True),
        Item("present_input_voltage", 144, 2, R, 120),
        Item("present_temperature", 146, 1, R, 31),
    ]
    if xm:
        items += [Item("current_limit", 38, 2, RW, 1193, maximum=1193),
                  Item("goal_current", 102, 2, RW, 0, signed=True, minimum=-1193, maximum=1193)]
    return sorted(items, key=lambda i: i.address)


class ControlTable:
    def __init__(self, model: ServoModel) -> None:
        self.model = model
        self.items = _common(model)
        self._by_name = {item.name: item for item in self.items}
        self._by_address = {item.address: item for item in self.items}
        self.size = max(i.address + i.size for i in self.items)

    def __getitem__(self, name: str) -> Item:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"{self.model.name} has no control table item {name!r}") from None

    def at(self, address: int) -> Item | None:
        return self._by_address.get(address)

    def items_in(self, address: int, length: int) -> list[Item]:
        return [i for i in self.items if address <= i.address and i.address + i.size <= address + length]

    def defaults(self) -> bytearray:
        memory = bytearray(self.size)
        for item in self.items:
            memory[item.address : item.address + item.size] = item.encode(item.default)
        return memory

    @property
    def operating_modes(self) -> set[int]:
        return {1, 3, 4, 16} if self.model is not ServoModel.XM430_W350 else {0, 1, 3, 4, 5, 16}


TABLES = {model: ControlTable(model) for model in ServoModel}


# Unit conversions -----------------------------------------------------------------------

def ticks_to_radians(ticks: int) -> float:
    return (ticks - CENTRE_TICKS) * 2.0 * math.pi / TICKS_PER_REVOLUTION


def radians_to_ticks(radians: float) -> int:
    if not math.isfinite(radians):
        raise ValueError(f"joint angle must be finite, got {radians}")
    return round(radians * TICKS_PER_REVOLUTION / (2.0 * math.pi)) + CENTRE_TICKS


def velocity_units_to_rad_s(units: int) -> float:
    return units * RPM_PER_VELOCITY_UNIT * 2.0 * math.pi / 60.0


def rad_s_to_velocity_units(rad_s: float) -> int:
    return round(rad_s * 60.0 / (2.0 * math.pi * RPM_PER_VELOCITY_UNIT))


def current_units_to_amperes(units: int) -> float:
    """XM430 Present/Goal Current: 2.69 mA per unit."""
    return units * 2.69e-3


def u32(value: int) -> bytes:
    return struct.pack("<i" if value < 0 else "<I", value)
