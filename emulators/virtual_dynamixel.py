"""A virtual Dynamixel Protocol 2.0 bus on a pseudo-terminal: X-series servos that answer as
real ones do, including their refusals.

- Full control tables with defaults (`firmware_bridge.protocols.dynamixel.control_table`).
- EEPROM (below address 64) write-protected while torque is on: Access error.
- Read-only items: Access error. Writes not aligned to whole items: Data Length error. Values
  outside an item's range: Data Range error; beyond the configured position or velocity
  limits: Data Limit error.
- Shadow servos (Secondary ID = their master's id) follow writes to the master and do not
  answer; broadcast, sync and bulk writes get no status, as on the real bus.
- Status Return Level 0/1/2; PING, READ, WRITE, REG_WRITE + ACTION, REBOOT, FACTORY_RESET,
  CLEAR, SYNC_READ/WRITE, BULK_READ/WRITE. FAST_SYNC_READ and FAST_BULK_READ get an
  Instruction error, as from a servo whose firmware predates them.
- Fault injection per servo: no reply, a corrupted reply, a hardware error (alert bit set,
  Hardware Error Status = overload, torque off).
- Motion: in position mode a servo moves to its goal along the profile (velocity-based, or
  time-based with Drive Mode bit 2), linearly; `JointBody` is the seam a physics body replaces.
- Bus Watchdog (98), as the e-manual describes it: with torque on and the item at 1..127, a
  servo that hears no instruction packet for that many 20 ms stops where it is (no deceleration:
  the e-manual applies the profiles as 0), the item reads -1, and goal writes get Data Range
  Error until the item is written 0. A servo hears what is addressed to its id or to the master
  it shadows, broadcasts, and sync and bulk instructions that list either; whether real firmware
  also counts packets for other ids is not stated, and this is the stricter reading.
"""

from __future__ import annotations

import enum
import struct
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from emulators.emulator import EmulatedDevice
from emulators.pty import PseudoTerminal
from firmware_bridge.protocols.dynamixel import packets as p
from firmware_bridge.protocols.dynamixel.control_table import (
    BUS_WATCHDOG_EXPIRED,
    BUS_WATCHDOG_UNIT_S,
    EEPROM_END,
    RPM_PER_VELOCITY_UNIT,
    TABLES,
    TICKS_PER_REVOLUTION,
    WATCHDOG_LOCKED_GOALS,
    X_SERIES_BAUD_RATES,
    Access,
    ServoModel,
    radians_to_ticks,
)
from firmware_bridge.protocols.dynamixel.errors import HardwareError
from robot_core.description import LOCOBOT_WX250S, ArmDescription

E = p.StatusErrorCode


class Fault(enum.Enum):
    NO_REPLY = "no_reply"
    CORRUPT_REPLY = "corrupt_reply"
    #: Before each reply, an empty status, as a late answer to an earlier instruction (a write
    #: retried after a timeout, whose first status came after all) arrives in the next exchange.
    LATE_EARLIER_REPLY = "late_earlier_reply"
    HARDWARE_ERROR = "hardware_error"


@dataclass(frozen=True)
class ServoSpec:
    id: int
    model: ServoModel
    name: str = ""
    secondary_id: int = 255  # 255: none; else the id of the master this shadow follows
    drive_mode: int = 0
    min_position: int = 0
    max_position: int = 4095


def servos_of(arm: ArmDescription) -> tuple[ServoSpec, ...]:
    """The servos a LoCoBot arm variant has on its bus, shadows included, from its description."""
    specs = []
    for joint in arm.joints:
        # EEPROM keeps the limits a robot was set up with; the driver writes them again at start.
        limits = {"min_position": radians_to_ticks(joint.min_rad),
                  "max_position": radians_to_ticks(joint.max_rad)}
        specs.append(ServoSpec(joint.servo_id, joint.model, joint.name,
                               drive_mode=1 if joint.reverse else 0, **limits))
        specs += [ServoSpec(shadow, joint.model, f"{joint.name}_shadow", secondary_id=joint.servo_id,
                            drive_mode=1, **limits) for shadow in joint.shadow_ids]
    return tuple(sorted(specs, key=lambda spec: spec.id))


#: The LoCoBot wx250s bus: the arm with two shadow servos, the gripper, and the 2XL430 pan/tilt.
LOCOBOT_WX250S_SERVOS = servos_of(LOCOBOT_WX250S)


class JointBody(Protocol):
    """What a servo drives: joint targets in, joint positions out (ticks, monotonic seconds).

    The kinematic body below backs the emulator; the physics twin can stand in for it.
    """

    def move_to(self, goal: float, duration: float, now: float) -> None: ...

    def hold(self, now: float) -> None: ...

    def sample(self, now: float) -> tuple[float, float]: ...


class KinematicJoint:
    """Moves linearly from where it is to the goal in the given time."""

    def __init__(self, position: float = 2048.0) -> None:
        self._start = self._goal = position
        self._started = self._duration = 0.0

    def sample(self, now: float) -> tuple[float, float]:
        """(position ticks, velocity ticks/s) at `now`."""
        if self._duration <= 0 or now >= self._started + self._duration:
            return self._goal, 0.0
        fraction = max(0.0, (now - self._started) / self._duration)
        return (self._start + (self._goal - self._start) * fraction,
                (self._goal - self._start) / self._duration)

    def move_to(self, goal: float, duration: float, now: float) -> None:
        self._start, _ = self.sample(now)
        self._goal, self._started, self._duration = goal, now, duration

    def hold(self, now: float) -> None:
        self.move_to(self.sample(now)[0], 0.0, now)


class VirtualServo:
    def __init__(self, spec: ServoSpec, body: JointBody | None = None) -> None:
        self.spec = spec
        self.table = TABLES[spec.model]
        self.memory = self._fresh_memory()
        self.body: JointBody = body or KinematicJoint()
        self.fault: Fault | None = None
        self.registered: tuple[int, bytes] | None = None
        #: When the servo last heard an instruction packet addressed to it (its Bus Watchdog's
        #: reference), and when its watchdog last ran out (None: never).
        self.heard_at = time.monotonic()
        self.watchdog_expired_at: float | None = None

    def _fresh_memory(self) -> bytearray:
        memory = self.table.defaults()
        for name, value in (("id", self.spec.id), ("secondary_id", self.spec.secondary_id),
                            ("drive_mode", self.spec.drive_mode),
                            ("min_position_limit", self.spec.min_position),
                            ("max_position_limit", self.spec.max_position)):
            item = self.table[name]
            memory[item.address : item.address + item.size] = item.encode(value)
        return memory

    def get(self, name: str) -> int:
        item = self.table[name]
        return item.decode(bytes(self.memory[item.address : item.address + item.size]))

    def _set(self, name: str, value: int) -> None:
        item = self.table[name]
        self.memory[item.address : item.address + item.size] = item.encode(value)

    @property
    def id(self) -> int:
        return self.get("id")

    @property
    def secondary_id(self) -> int:
        return self.get("secondary_id")

    @property
    def error_byte_flags(self) -> int:
        return 0x80 if self.get("hardware_error_status") else 0

    # -- time ---------------------------------------------------------------------------

    def update(self, now: float) -> None:
        position, velocity = self.body.sample(now)
        self._set("present_position", round(position))
        self._set("present_velocity", round(velocity * 60.0 / TICKS_PER_REVOLUTION / RPM_PER_VELOCITY_UNIT))
        self._set("moving", 1 if velocity else 0)

    # -- bus watchdog -----------------------------------------------------------------------

    def hear(self, now: float) -> None:
        """An instruction packet addressed to this servo arrived: its watchdog starts again."""
        self.heard_at = now

    def watchdog_deadline(self) -> float | None:
        """When the watchdog runs out unless an instruction comes; None while it is not watching
        (disarmed, already expired, or torque off: the e-manual watches with torque on only)."""
        units = self.get("bus_watchdog")
        if units <= 0 or not self.get("torque_enable"):
            return None
        return self.heard_at + units * BUS_WATCHDOG_UNIT_S

    def expire_watchdog(self, now: float) -> bool:
        """Stop the servo if its watchdog has run out by `now`; True if it did just now."""
        deadline = self.watchdog_deadline()
        if deadline is None or now < deadline:
            return False
        # Held where it was at the deadline itself, so how often this is checked does not move
        # the stop; the goal stays as written, but no new goal is taken (check_write).
        self.body.hold(deadline)
        self._set("bus_watchdog", BUS_WATCHDOG_EXPIRED)
        self.watchdog_expired_at = deadline
        return True

    def _start_motion(self, goal: int, now: float) -> None:
        position, _ = self.body.sample(now)
        profile_velocity = self.get("profile_velocity")
        if self.get("drive_mode") & 0x04:  # time-based profile: the value is the duration in ms
            duration = profile_velocity / 1000.0
        else:
            units = profile_velocity or self.get("velocity_limit") or 1
            ticks_per_s = units * RPM_PER_VELOCITY_UNIT * TICKS_PER_REVOLUTION / 60.0
            duration = abs(goal - position) / ticks_per_s
        self.body.move_to(float(goal), duration, now)

    # -- access -------------------------------------------------------------------------

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        if address + length > len(self.memory) + 512:  # beyond the table and indirect data
            return int(E.ACCESS), b""
        data = bytes(self.memory[address : address + length])
        return 0, data.ljust(length, b"\x00")

    def check_write(self, address: int, data: bytes) -> int:
        items = self.table.items_in(address, len(data))
        if not items or items[0].address != address or sum(i.size for i in items) != len(data):
            return int(E.DATA_LENGTH)
        torque_on = self.get("torque_enable") == 1
        watchdog_expired = self.get("bus_watchdog") == BUS_WATCHDOG_EXPIRED
        for item in items:
            value = item.decode(data[item.address - address :])
            if watchdog_expired and item.name in WATCHDOG_LOCKED_GOALS:
                return int(E.DATA_RANGE)  # the e-manual: goals are read-only until cleared
            if watchdog_expired and item.name == "bus_watchdog" and value != 0:
                # UNVERIFIED either way: the e-manual names only 0 as clearing the error, so only 0
                # does here, and a driver that re-arms any other way fails in tests, not on a robot.
                return int(E.DATA_RANGE)
            if item.access is Access.R:
                return int(E.ACCESS)
            if item.eeprom and torque_on:
                return int(E.ACCESS)
            if (item.minimum is not None and value < item.minimum) or (
                    item.maximum is not None and value > item.maximum):
                return int(E.DATA_RANGE)
            if item.name == "operating_mode" and value not in self.table.operating_modes:
                return int(E.DATA_RANGE)
            if item.name == "goal_position" and self.get("operating_mode") == 3 and not (
                    self.get("min_position_limit") <= value <= self.get("max_position_limit")):
                return int(E.DATA_LIMIT)
            if item.name == "goal_velocity" and abs(value) > self.get("velocity_limit"):
                return int(E.DATA_LIMIT)
        return 0

    def write(self, address: int, data: bytes, now: float) -> int:
        error = self.check_write(address, data)
        if error:
            return error
        before_torque = self.get("torque_enable")
        self.memory[address : address + len(data)] = data
        if self.get("torque_enable") and not before_torque:
            # Enabling torque holds the servo where it is.
            self._set("goal_position", round(self.body.sample(now)[0]))
            self.body.hold(now)
        goal_item = self.table["goal_position"]
        if address <= goal_item.address < address + len(data) and self.get("torque_enable"):
            self._start_motion(self.get("goal_position"), now)
        return 0

    def reboot(self, now: float) -> None:
        eeprom = bytes(self.memory[:EEPROM_END])
        self.memory = self.table.defaults()
        self.memory[:EEPROM_END] = eeprom
        self.body.hold(now)
        self.update(now)

    def factory_reset(self, mode: int, now: float) -> None:
        servo_id, baud = self.get("id"), self.get("baud_rate")
        self.memory = self._fresh_memory()
        if mode in (0x01, 0x02):
            self._set("id", servo_id)
        if mode == 0x02:
            self._set("baud_rate", baud)
        self.reboot(now)

    def inject(self, fault: Fault | None) -> None:
        self.fault = fault
        if fault is Fault.HARDWARE_ERROR:
            self._set("hardware_error_status", int(HardwareError.OVERLOAD))
            self._set("torque_enable", 0)
        elif fault is None:
            self._set("hardware_error_status", 0)


@dataclass
class BusCounters:
    instructions: int = 0
    statuses_sent: int = 0
    by_instruction: dict[str, int] = field(default_factory=dict)
    wrong_rate_bytes: int = 0  # received while the host's line ran at no servo's rate


class VirtualDynamixelBus(EmulatedDevice):
    THREAD_NAME = "virtual-dynamixel"

    def __init__(
        self, servos: tuple[ServoSpec, ...] = LOCOBOT_WX250S_SERVOS, link: str | Path | None = None
    ) -> None:
        super().__init__()
        self.servos = [VirtualServo(spec) for spec in servos]
        self.pty = PseudoTerminal(link)
        self._parser = p.PacketParser()
        self._lock = threading.Lock()
        self.counters = BusCounters()

    @property
    def path(self) -> str:
        return self.pty.path

    def servo(self, servo_id: int) -> VirtualServo:
        return next(s for s in self.servos if s.id == servo_id)

    def _shutdown(self) -> None:
        self.pty.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            data = self.pty.read(timeout=0.01)
            if not data:
                # Watchdogs are checked only while the line is quiet (at least every 10 ms then):
                # after a stall of this thread the packets it missed are still in the pty's
                # buffer, and must not read as the host's silence.
                with self._lock:
                    self.expire_watchdogs(time.monotonic())
                continue
            if not self._at_servo_rate():
                self.counters.wrong_rate_bytes += len(data)
                continue
            for packet in self._parser.feed(data):
                if not packet.is_status:
                    with self._lock:
                        replies = self.handle(packet, time.monotonic())
                    for reply in replies:
                        self.pty.write(reply)

    def _at_servo_rate(self) -> bool:
        """Whether the host's line runs at a rate some servo listens at (its Baud Rate item): at
        any other the servos see framing errors, never a packet, and stay silent."""
        host = self.pty.line_rate()
        if host is None:
            return True  # a rate termios cannot name: do not second-guess it
        with self._lock:
            rates = {X_SERIES_BAUD_RATES[servo.get("baud_rate")] for servo in self.servos}
        return host in rates

    # -- dispatch ---------------------------------------------------------------------------

    def expire_watchdogs(self, now: float) -> list[int]:
        """Stop every servo whose Bus Watchdog has run out by `now`; their ids."""
        return [servo.id for servo in self.servos if servo.expire_watchdog(now)]

    def _primary(self, servo_id: int) -> VirtualServo | None:
        return next((s for s in self.servos if s.id == servo_id), None)

    def _targets(self, servo_id: int) -> list[VirtualServo]:
        """The servo with this id and the shadows that follow it (every servo for broadcast)."""
        if servo_id == p.BROADCAST_ID:
            return list(self.servos)
        return [s for s in self.servos if s.id == servo_id or s.secondary_id == servo_id]

    def _status(self, servo: VirtualServo, error: int, params: bytes = b"", *, level: int = 1) -> list[bytes]:
        """A reply, if this servo answers this kind of instruction (Status Return Level)."""
        if servo.fault is Fault.NO_REPLY or servo.get("status_return_level") < level:
            return []
        packet = bytearray(p.status_packet(servo.id, error | servo.error_byte_flags, params))
        if servo.fault is Fault.CORRUPT_REPLY:
            packet[-1] ^= 0x5A
        self.counters.statuses_sent += 1
        if servo.fault is Fault.LATE_EARLIER_REPLY:
            return [p.status_packet(servo.id, servo.error_byte_flags), bytes(packet)]
        return [bytes(packet)]

    def handle(self, packet: p.Packet, now: float) -> list[bytes]:
        """Replies to one instruction packet, in the order the servos would send them."""
        self.counters.instructions += 1
        try:
            name = p.Instruction(packet.instruction).name
        except ValueError:
            name = f"0x{packet.instruction:02x}"
        self.counters.by_instruction[name] = self.counters.by_instruction.get(name, 0) + 1
        for servo_id in _addressed_ids(packet):
            for servo in self._targets(servo_id):
                servo.hear(now)
        for servo in self.servos:
            servo.update(now)
        handler = getattr(self, f"_on_{name.lower()}", None)
        if handler is None:
            primary = self._primary(packet.id)
            return self._status(primary, int(E.INSTRUCTION)) if primary else []
        try:
            return handler(packet, now)
        except (IndexError, struct.error):  # parameters too short for the instruction
            primary = self._primary(packet.id)
            return self._status(primary, int(E.DATA_LENGTH)) if primary else []

    def _on_ping(self, packet: p.Packet, now: float) -> list[bytes]:
        servos = self.servos if packet.id == p.BROADCAST_ID else [s for s in [self._primary(packet.id)] if s]
        replies: list[bytes] = []
        for servo in servos:
            params = struct.pack("<HB", servo.get("model_number"), servo.get("firmware_version"))
            replies += self._status(servo, 0, params, level=0)
        return replies

    def _on_read(self, packet: p.Packet, now: float) -> list[bytes]:
        address, length = struct.unpack_from("<HH", packet.params)
        servo = self._primary(packet.id)
        if servo is None:
            return []
        error, data = servo.read(address, length)
        return self._status(servo, error, data)

    def _write_each(self, servo_id: int, address: int, data: bytes, now: float) -> int:
        error = 0
        for servo in self._targets(servo_id):
            result = servo.write(address, data, now)
            if servo.id == servo_id:
                error = result
        return error

    def _on_write(self, packet: p.Packet, now: float) -> list[bytes]:
        (address,) = struct.unpack_from("<H", packet.params)
        error = self._write_each(packet.id, address, packet.params[2:], now)
        servo = self._primary(packet.id)
        return self._status(servo, error, level=2) if servo and packet.id != p.BROADCAST_ID else []

    def _on_reg_write(self, packet: p.Packet, now: float) -> list[bytes]:
        (address,) = struct.unpack_from("<H", packet.params)
        servo = self._primary(packet.id)
        for target in self._targets(packet.id):
            target.registered = (address, packet.params[2:])
            target._set("registered_instruction", 1)
        return self._status(servo, 0, level=2) if servo and packet.id != p.BROADCAST_ID else []

    def _on_action(self, packet: p.Packet, now: float) -> list[bytes]:
        error = 0
        for target in self._targets(packet.id):
            if target.registered is None:
                error = int(E.INSTRUCTION) if target.id == packet.id else error
                continue
            address, data = target.registered
            result = target.write(address, data, now)
            target.registered = None
            target._set("registered_instruction", 0)
            if target.id == packet.id:
                error = result
        servo = self._primary(packet.id)
        return self._status(servo, error, level=2) if servo and packet.id != p.BROADCAST_ID else []

    def _on_reboot(self, packet: p.Packet, now: float) -> list[bytes]:
        servo = self._primary(packet.id)
        if servo is None:
            return []
        replies = self._status(servo, 0, level=2)
        servo.reboot(now)
        return replies

    def _on_factory_reset(self, packet: p.Packet, now: float) -> list[bytes]:
        servo = self._primary(packet.id)
        if servo is None:
            return []
        if servo.get("torque_enable"):
            return self._status(servo, int(E.ACCESS), level=2)
        replies = self._status(servo, 0, level=2)
        servo.factory_reset(packet.params[0] if packet.params else 0xFF, now)
        return replies

    def _on_clear(self, packet: p.Packet, now: float) -> list[bytes]:
        servo = self._primary(packet.id)
        return self._status(servo, 0, level=2) if servo else []

    def _on_sync_read(self, packet: p.Packet, now: float) -> list[bytes]:
        address, length = struct.unpack_from("<HH", packet.params)
        replies: list[bytes] = []
        for servo_id in packet.params[4:]:
            servo = self._primary(servo_id)
            if servo is not None:
                error, data = servo.read(address, length)
                replies += self._status(servo, error, data)
        return replies

    def _on_sync_write(self, packet: p.Packet, now: float) -> list[bytes]:
        (address,) = struct.unpack_from("<H", packet.params)
        for servo_id, data in _sync_write_entries(packet.params):
            self._write_each(servo_id, address, data, now)
        return []

    def _on_bulk_read(self, packet: p.Packet, now: float) -> list[bytes]:
        replies: list[bytes] = []
        for servo_id, address, length in _bulk_read_entries(packet.params):
            servo = self._primary(servo_id)
            if servo is not None:
                error, data = servo.read(address, length)
                replies += self._status(servo, error, data)
        return replies

    def _refuse_fast_read(self, first_id: int) -> list[bytes]:
        servo = self._primary(first_id)
        return self._status(servo, int(E.INSTRUCTION)) if servo else []

    def _on_fast_sync_read(self, packet: p.Packet, now: float) -> list[bytes]:
        return self._refuse_fast_read(packet.params[4])

    def _on_fast_bulk_read(self, packet: p.Packet, now: float) -> list[bytes]:
        return self._refuse_fast_read(packet.params[0])

    def _on_bulk_write(self, packet: p.Packet, now: float) -> list[bytes]:
        for servo_id, address, data in _bulk_write_entries(packet.params):
            self._write_each(servo_id, address, data, now)
        return []


# -- the parameters of sync and bulk instructions: shared by their handlers and by the watchdog's
# -- question of whom a packet addresses ------------------------------------------------------

def _sync_write_entries(params: bytes) -> Iterator[tuple[int, bytes]]:
    """(id, data) per servo of a SYNC_WRITE."""
    _, length = struct.unpack_from("<HH", params)
    body = params[4:]
    for offset in range(0, len(body) - length, length + 1):
        yield body[offset], body[offset + 1 : offset + 1 + length]


def _bulk_read_entries(params: bytes) -> Iterator[tuple[int, int, int]]:
    """(id, address, length) per servo of a BULK_READ or FAST_BULK_READ."""
    for offset in range(0, len(params) - 4, 5):
        yield struct.unpack_from("<BHH", params, offset)


def _bulk_write_entries(params: bytes) -> Iterator[tuple[int, int, bytes]]:
    """(id, address, data) per servo of a BULK_WRITE."""
    offset = 0
    while offset + 5 <= len(params):
        servo_id, address, length = struct.unpack_from("<BHH", params, offset)
        yield servo_id, address, params[offset + 5 : offset + 5 + length]
        offset += 5 + length


def _addressed_ids(packet: p.Packet) -> list[int]:
    """The ids an instruction packet is for: those a sync or bulk instruction lists, else its
    own id (broadcast included, which `_targets` widens to every servo)."""
    instruction, params = packet.instruction, packet.params
    try:
        if instruction in (p.Instruction.SYNC_READ, p.Instruction.FAST_SYNC_READ):
            return list(params[4:])
        if instruction == p.Instruction.SYNC_WRITE:
            return [servo_id for servo_id, _ in _sync_write_entries(params)]
        if instruction in (p.Instruction.BULK_READ, p.Instruction.FAST_BULK_READ):
            return [servo_id for servo_id, _, _ in _bulk_read_entries(params)]
        if instruction == p.Instruction.BULK_WRITE:
            return [servo_id for servo_id, _, _ in _bulk_write_entries(params)]
    except struct.error:  # too short to list anyone: the handler answers it as such
        return []
    return [packet.id]
