"""CiA 402 wheel drives over CANopen, with the `canopen` package.

One object dictionary (built here, shared by the host and the emulated drive) holds what a
velocity-mode wheel drive needs. The host side drives the CiA 402 state machine with
canopen's own tables (`canopen.profiles.p402.State402`) over SDO, sets the target velocity,
reads actual velocity and position, resets faults, and watches the drive's heartbeat.

SDO per command costs one round trip (about a millisecond on a 1 Mbit/s bus), fine at the
base's 50 Hz; mapping the command and feedback to PDOs is the next step where it is not.

`send_quick_stop` is the stop from outside the driver (`ease drive`, when the base driver has
died): the same SDO write of the controlword, as raw frames on a bus of its own, to every drive
at once and with one bounded wait for their answers.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import can
import canopen
from canopen.objectdictionary import ObjectDictionary, ODVariable, datatypes
from canopen.profiles.p402 import OperationMode, State402

CONTROLWORD, STATUSWORD = 0x6040, 0x6041
MODES_OF_OPERATION, MODES_DISPLAY, SUPPORTED_MODES = 0x6060, 0x6061, 0x6502
TARGET_VELOCITY, VELOCITY_ACTUAL, POSITION_ACTUAL = 0x60FF, 0x606C, 0x6064
ERROR_CODE, HEARTBEAT_TIME, DEVICE_TYPE = 0x603F, 0x1017, 0x1000
PROFILE_VELOCITY = OperationMode.NAME2CODE["PROFILED VELOCITY"]  # 3
FAULT_RESET = 0x0080
#: Controlword "quick stop": enable voltage set, quick stop clear. From OPERATION ENABLED the
#: drive brakes to standstill (QUICK STOP ACTIVE); a later enable resumes only from target zero.
QUICK_STOP = State402.CW_QUICK_STOP
# SDO (CiA 301): requests to 0x600 + node id, answers from 0x580 + node id. An expedited download
# of 2 bytes starts 0x2B; the drive confirms with 0x60 or refuses with 0x80 and an abort code.
SDO_REQUEST, SDO_ANSWER = 0x600, 0x580
_DOWNLOAD_2_BYTES, _DOWNLOAD_CONFIRMED, _ABORT = 0x2B, 0x60, 0x80


def _variable(name: str, index: int, data_type: int, access: str, default: int = 0) -> ODVariable:
    variable = ODVariable(name, index, 0)
    variable.data_type, variable.access_type, variable.default = data_type, access, default
    return variable


def wheel_drive_dictionary() -> ObjectDictionary:
    dictionary = ObjectDictionary()
    for variable in (
        _variable("Device type", DEVICE_TYPE, datatypes.UNSIGNED32, "ro", 0x00020192),  # CiA 402
        _variable("Producer heartbeat time", HEARTBEAT_TIME, datatypes.UNSIGNED16, "rw", 0),
        _variable("Error code", ERROR_CODE, datatypes.UNSIGNED16, "ro"),
        _variable("Controlword", CONTROLWORD, datatypes.UNSIGNED16, "rw"),
        _variable("Statusword", STATUSWORD, datatypes.UNSIGNED16, "ro", 0x0040),
        _variable("Modes of operation", MODES_OF_OPERATION, datatypes.INTEGER8, "rw"),
        _variable("Modes of operation display", MODES_DISPLAY, datatypes.INTEGER8, "ro"),
        _variable("Position actual value", POSITION_ACTUAL, datatypes.INTEGER32, "ro"),
        _variable("Velocity actual value", VELOCITY_ACTUAL, datatypes.INTEGER32, "ro"),
        _variable("Target velocity", TARGET_VELOCITY, datatypes.INTEGER32, "rw"),
        # Profile velocity (bit 2) and cyclic synchronous velocity (bit 8).
        _variable("Supported drive modes", SUPPORTED_MODES, datatypes.UNSIGNED32, "ro", 0x0104),
    ):
        dictionary.add_object(variable)
    return dictionary


def state_of(statusword: int) -> str:
    """The CiA 402 state name a statusword reports ("OPERATION ENABLED", "FAULT", ...)."""
    for state, (mask, value) in State402.SW_MASK.items():
        if statusword & mask == value:
            return state
    return "UNKNOWN"


class DriveError(RuntimeError):
    pass


class DriveFaultError(DriveError):
    def __init__(self, node_id: int, error_code: int) -> None:
        super().__init__(f"wheel drive {node_id} is in FAULT (error code 0x{error_code:04X}); "
                         "reset it with reset_fault() once the cause is cleared")
        self.error_code = error_code


class HeartbeatLostError(DriveError):
    pass


@dataclass(frozen=True)
class WheelDriveConfig:
    node_id: int
    #: Encoder counts per wheel revolution, after the gearbox.
    counts_per_revolution: int = 4096
    heartbeat_period_ms: int = 100
    #: No heartbeat for this long means the drive is gone.
    heartbeat_timeout_s: float = 0.35
    state_timeout_s: float = 1.0


class WheelDrive:
    """The host side of one CiA 402 velocity-mode wheel drive."""

    def __init__(self, network: canopen.Network, config: WheelDriveConfig) -> None:
        self.config = config
        self.node = canopen.RemoteNode(config.node_id, wheel_drive_dictionary())
        network.add_node(self.node)
        self._heartbeat_at: float | None = None
        self._lock = threading.Lock()
        self.node.nmt.add_heartbeat_callback(self._on_heartbeat)

    def _on_heartbeat(self, state: int) -> None:
        with self._lock:
            self._heartbeat_at = time.monotonic()

    # -- liveness -----------------------------------------------------------------------

    def start_heartbeat_monitor(self) -> None:
        """Ask the drive to send heartbeats (0x1017) so that `alive` means something."""
        self.node.sdo[HEARTBEAT_TIME].raw = self.config.heartbeat_period_ms

    @property
    def alive(self) -> bool:
        with self._lock:
            at = self._heartbeat_at
        return at is not None and time.monotonic() - at < self.config.heartbeat_timeout_s

    def check_alive(self) -> None:
        if not self.alive:
            raise HeartbeatLostError(
                f"no heartbeat from wheel drive {self.config.node_id} for "
                f"{self.config.heartbeat_timeout_s:g} s: check its power and the CAN wiring")

    # -- state machine ------------------------------------------------------------------

    @property
    def statusword(self) -> int:
        return int(self.node.sdo[STATUSWORD].raw)

    @property
    def state(self) -> str:
        return state_of(self.statusword)

    def _command(self, controlword: int) -> None:
        self.node.sdo[CONTROLWORD].raw = controlword

    def enable(self) -> None:
        """Profile velocity mode, target zero, then walk the state machine to OPERATION ENABLED."""
        self.node.sdo[MODES_OF_OPERATION].raw = PROFILE_VELOCITY
        if int(self.node.sdo[MODES_DISPLAY].raw) != PROFILE_VELOCITY:
            raise DriveError(f"wheel drive {self.config.node_id} refused profile velocity mode")
        self.node.sdo[TARGET_VELOCITY].raw = 0
        self._walk_to("OPERATION ENABLED")

    def disable(self) -> None:
        self.node.sdo[TARGET_VELOCITY].raw = 0
        self._walk_to("SWITCH ON DISABLED")

    def _walk_to(self, target: str) -> None:
        deadline = time.monotonic() + self.config.state_timeout_s
        state = self.state
        while state != target:
            if state == "FAULT":
                raise DriveFaultError(self.config.node_id, int(self.node.sdo[ERROR_CODE].raw))
            step = target if (state, target) in State402.TRANSITIONTABLE else (
                State402.next_state_indirect(state))
            if (state, step) not in State402.TRANSITIONTABLE:
                raise DriveError(f"wheel drive {self.config.node_id}: no way from {state} to {target}")
            self._command(State402.TRANSITIONTABLE[(state, step)])
            state = self.state
            if time.monotonic() > deadline:
                raise DriveError(f"wheel drive {self.config.node_id} stuck in {state} "
                                 f"on the way to {target}")

    def reset_fault(self) -> None:
        """A rising edge on the fault-reset bit; the drive goes to SWITCH ON DISABLED."""
        self._command(0)
        self._command(FAULT_RESET)
        if self.state == "FAULT":
            raise DriveFaultError(self.config.node_id, int(self.node.sdo[ERROR_CODE].raw))

    # -- motion ---------------------------------------------------------------------------

    def _counts(self, rad: float) -> float:
        return rad * self.config.counts_per_revolution / (2.0 * math.pi)

    def _radians(self, counts: float) -> float:
        return counts * 2.0 * math.pi / self.config.counts_per_revolution

    def set_velocity(self, rad_s: float) -> None:
        if not math.isfinite(rad_s):
            raise ValueError(f"wheel velocity must be finite, got {rad_s}")
        self.node.sdo[TARGET_VELOCITY].raw = round(self._counts(rad_s))

    def velocity(self) -> float:
        """Actual wheel velocity, rad/s."""
        return self._radians(int(self.node.sdo[VELOCITY_ACTUAL].raw))

    def position(self) -> float:
        """Actual wheel position, rad."""
        return self._radians(int(self.node.sdo[POSITION_ACTUAL].raw))


# -- the quick stop from outside the driver ----------------------------------------------------

def controlword_request(node_id: int, controlword: int) -> can.Message:
    """The SDO request that writes `controlword` to 0x6040:00 of drive `node_id`."""
    data = struct.pack("<BHBH2x", _DOWNLOAD_2_BYTES, CONTROLWORD, 0, controlword)
    return can.Message(arbitration_id=SDO_REQUEST + node_id, data=data, is_extended_id=False)


def _controlword_answer(message: can.Message, node_ids: Sequence[int]) -> tuple[int, str] | None:
    """(node id, "accepted" or why not) if `message` answers a controlword write, else None."""
    node_id = message.arbitration_id - SDO_ANSWER
    if node_id not in node_ids or len(message.data) < 8:
        return None
    command, index, subindex, abort_code = struct.unpack("<BHBI", bytes(message.data[:8]))
    if (index, subindex) != (CONTROLWORD, 0):
        return None
    if command == _DOWNLOAD_CONFIRMED:
        return node_id, "accepted"
    if command == _ABORT:
        return node_id, f"refused (SDO abort 0x{abort_code:08X})"
    return None


def send_quick_stop(bus: can.BusABC, node_ids: Sequence[int], answer_timeout_s: float) -> dict[int, str]:
    """Quick stop to every drive in `node_ids`, all sent before any answer is awaited (a silent
    drive must not delay the others' stop), then their answers within `answer_timeout_s`:
    node id -> "accepted" or the refusal. A drive that did not answer is missing; the command
    may still have reached it. Raises can.CanError if the bus cannot send."""
    for node_id in node_ids:
        bus.send(controlword_request(node_id, QUICK_STOP))
    answers: dict[int, str] = {}
    deadline = time.monotonic() + answer_timeout_s
    while len(answers) < len(set(node_ids)) and (remaining := deadline - time.monotonic()) > 0:
        message = bus.recv(timeout=remaining)
        if message is None:
            break
        answer = _controlword_answer(message, node_ids)
        if answer is not None:
            answers.setdefault(*answer)
    return answers
