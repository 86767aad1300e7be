"""Virtual CiA 402 wheel drives: `canopen` local nodes on a python-can virtual channel.

Each drive runs the CiA 402 state machine on controlword writes, accepts profile velocity
mode, ramps its actual velocity to the target while OPERATION ENABLED and to zero in every other
state (a quick stop's QUICK STOP ACTIVE included: it brakes on the same limit, as the dictionary
has no quick stop deceleration, 0x6085, to set another), integrates position, sends heartbeats
when asked (0x1017), and can be made to fault (with an EMCY) or fall silent. `WheelMotion` is
the seam a physics body replaces.
"""

from __future__ import annotations

import struct
import threading
import time
from dataclasses import dataclass

import canopen

from emulators.emulator import EmulatedDevice
from firmware_bridge.links.can import CanConfig, open_network
from firmware_bridge.protocols import cia402 as c

#: Statusword of each state (canopen's SW_MASK values).
_STATUSWORD = {state: value for state, (_, value) in c.State402.SW_MASK.items()}


@dataclass
class WheelMotion:
    """Actual velocity follows the target within an acceleration limit (counts/s, counts/s^2)."""

    acceleration: float = 40_000.0
    velocity: float = 0.0
    position: float = 0.0

    def advance(self, target: float, dt: float) -> None:
        step = self.acceleration * dt
        self.velocity += max(-step, min(step, target - self.velocity))
        self.position += self.velocity * dt


class VirtualWheelDrive:
    def __init__(self, network: canopen.Network, node_id: int) -> None:
        self.node = canopen.LocalNode(node_id, c.wheel_drive_dictionary())
        network.add_node(self.node)
        self.state = "SWITCH ON DISABLED"
        self.motion = WheelMotion()
        self._lock = threading.Lock()
        self._last_controlword = 0
        self.node.add_write_callback(self._on_write)
        self._store(c.STATUSWORD, "H", _STATUSWORD[self.state])
        self.node.nmt.state = "PRE-OPERATIONAL"

    def _store(self, index: int, fmt: str, value: int) -> None:
        self.node.data_store.setdefault(index, {})[0] = struct.pack("<" + fmt, value)

    def _read(self, index: int, fmt: str) -> int:
        raw = self.node.data_store.get(index, {}).get(0)
        return struct.unpack("<" + fmt, raw)[0] if raw else 0

    def _on_write(self, index: int, subindex: int, od: object, data: bytes) -> None:
        if index == c.CONTROLWORD:
            (word,) = struct.unpack("<H", data)
            with self._lock:
                self._transition(word)
        elif index == c.MODES_OF_OPERATION:
            (mode,) = struct.unpack("<b", data)
            if mode in (c.PROFILE_VELOCITY, 9):
                self._store(c.MODES_DISPLAY, "b", mode)

    def _transition(self, word: int) -> None:
        """The CiA 402 device state machine, on one controlword."""
        rising_reset = word & c.FAULT_RESET and not self._last_controlword & c.FAULT_RESET
        self._last_controlword = word
        state = self.state
        if state == "FAULT":
            if rising_reset:
                state = "SWITCH ON DISABLED"
                self._store(c.ERROR_CODE, "H", 0)
        elif word & 0x82 == 0x00:  # disable voltage
            state = "SWITCH ON DISABLED"
        elif word & 0x86 == 0x02:  # quick stop
            state = "QUICK STOP ACTIVE" if state == "OPERATION ENABLED" else "SWITCH ON DISABLED"
        elif word & 0x87 == 0x06:  # shutdown
            if state in ("SWITCH ON DISABLED", "SWITCHED ON", "OPERATION ENABLED"):
                state = "READY TO SWITCH ON"
        elif word & 0x8F == 0x07:  # switch on / disable operation
            if state in ("READY TO SWITCH ON", "OPERATION ENABLED"):
                state = "SWITCHED ON"
        elif word & 0x8F == 0x0F and state in ("SWITCHED ON", "QUICK STOP ACTIVE"):  # enable
            state = "OPERATION ENABLED"
        self._enter(state)

    def _enter(self, state: str) -> None:
        self.state = state
        self._store(c.STATUSWORD, "H", _STATUSWORD[state])

    def fault(self, error_code: int = 0x7500) -> None:
        """Inject a fault (default: a communication error), with its EMCY message."""
        with self._lock:
            self._store(c.ERROR_CODE, "H", error_code)
            self._enter("FAULT")
        self.node.emcy.send(error_code, 0x01)

    def step(self, dt: float) -> None:
        with self._lock:
            enabled = self.state == "OPERATION ENABLED"
        target = self._read(c.TARGET_VELOCITY, "i") if enabled else 0
        self.motion.advance(target, dt)
        self._store(c.VELOCITY_ACTUAL, "i", round(self.motion.velocity))
        counts = round(self.motion.position)
        self._store(c.POSITION_ACTUAL, "i", (counts + 2**31) % 2**32 - 2**31)  # INT32 wraps

    def silence(self) -> None:
        """The drive loses power: its heartbeat stops."""
        self.node.nmt.stop_heartbeat()


class VirtualDriveBus(EmulatedDevice):
    """Drives on their own CANopen network on a virtual channel, stepped every `period_s`."""

    THREAD_NAME = "virtual-cia402"

    def __init__(self, channel: str, node_ids: tuple[int, ...] = (1, 2), period_s: float = 0.01) -> None:
        super().__init__()
        self.network = open_network(CanConfig(interface="virtual", channel=channel))
        self.drives = {node_id: VirtualWheelDrive(self.network, node_id) for node_id in node_ids}
        self.period_s = period_s

    def _shutdown(self) -> None:
        for drive in self.drives.values():
            drive.silence()
        self.network.disconnect()

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(self.period_s):
            now = time.monotonic()
            for drive in self.drives.values():
                drive.step(now - last)
            last = now
