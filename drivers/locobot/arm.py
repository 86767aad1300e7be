"""The arm and pan/tilt driver: Dynamixel servos in, joint states out, checked commands back.

At start it pings every servo of the configured arm (shadows included) and refuses to run with
a list of the missing ones; then, torque off, it sets operating mode, drive mode, profiles and
position limits, arms the servos' Bus Watchdog, and turns torque on. Every cycle one sync read
brings current, velocity and position of every joint; a joint command is checked against every
joint's limits and goes out as one sync write, or not at all. On shutdown the arm goes to its
sleep pose and torque off.

The Bus Watchdog (address 98) is what stops the arm when this process dies: the servos stop by
themselves once no instruction has come for its time (300 ms), with no process left on the
host to tell them. The cyclic read keeps it fed. When it ran out while the driver lived (the
driver stalled), the servos refuse goals until it is cleared, so the driver looks after any
such gap and once a second, re-arms it, and the next command moves the arm again.
"""

from __future__ import annotations

import logging
import struct
import threading
import time

from drivers.locobot.config import DYNAMIXEL_UDEV_HINT, ArmConfig
from drivers.locobot.errors import DeviceRefused
from firmware_bridge.bus.messages import DriverState, DriverStatus, JointStates
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic
from firmware_bridge.links.serial import SerialConfig, SerialLink, SerialLinkError
from firmware_bridge.protocols import dynamixel as d
from firmware_bridge.protocols.dynamixel.control_table import (
    BUS_WATCHDOG_EXPIRED,
    BUS_WATCHDOG_UNIT_S,
    TABLES,
    ServoModel,
    current_units_to_amperes,
    radians_to_ticks,
    ticks_to_radians,
    velocity_units_to_rad_s,
)
from robot_core.description import (
    ARMS,
    ArmDescription,
    JointSpec,
    bus_watchdog_units,
)
from robot_core.intake import JointCommandIntake, JointGoals, joint_intake_counters
from robot_core.rate import RateMeter
from robot_core.status import StatusPublisher

log = logging.getLogger(__name__)

# One sync read covers Present Current/Load (126, 2), Velocity (128, 4) and Position (132, 4).
STATE_ADDRESS, STATE_LENGTH = 126, 10
_X_SERIES = TABLES[ServoModel.XM430_W350]  # the items used here sit at the same address on every model


def _address(item: str) -> int:
    return _X_SERIES[item].address
POSITION_MODE = 3
TIME_BASED_PROFILE = 0x04
ARM_PROFILE_MS, ARM_ACCELERATION_MS = 2000, 300  # Interbotix defaults (time-based)
#: The shortest move a command may ask for: a time-based profile shorter than twice its
#: acceleration time is all acceleration. A profile velocity of 0 would mean "no limit" to an
#: X-series servo, so no command can ever write one.
MIN_PROFILE_MS = 2 * ARM_ACCELERATION_MS
HEAD_PROFILE, HEAD_ACCELERATION = 131, 15  # Interbotix defaults (velocity-based)
SLEEP_TIMEOUT_S = 3.0
#: A gap since the last instruction this near the watchdog's time may have let it run out (the
#: servos' clock is not ours): the driver looks before it sends anything else.
WATCHDOG_SUSPECT_FRACTION = 0.8
_WATCHDOG_ITEM = _X_SERIES["bus_watchdog"]


def profile_for(duration: float | None) -> int:
    """The time-based profile (ms) for a command's duration: the default for None or 0, and
    never below MIN_PROFILE_MS (the message schema bounds it above)."""
    if duration is None or duration <= 0:
        return ARM_PROFILE_MS
    return max(MIN_PROFILE_MS, round(duration * 1000))


def _i32(value: int) -> bytes:
    return struct.pack("<i", value)


class ArmDriver:
    def __init__(self, node: Node, config: ArmConfig) -> None:
        if config.model not in ARMS:
            raise DeviceRefused(f"unknown arm model {config.model!r}; known: {', '.join(ARMS)}")
        self.node = node
        self.config = config
        self.arm: ArmDescription = ARMS[config.model]
        self.watchdog_units = bus_watchdog_units(self.arm, config.rate_hz)
        self.watchdog_s = self.watchdog_units * BUS_WATCHDOG_UNIT_S
        #: When this driver last sent the servos an instruction (what feeds their watchdog).
        self._fed_at = time.monotonic()
        self.link = SerialLink(SerialConfig(config.port, config.baud, udev_hint=DYNAMIXEL_UDEV_HINT))
        try:
            self.link.open()
        except SerialLinkError as exc:
            raise DeviceRefused(str(exc)) from None
        self.bus = d.DynamixelBus(self.link, latency_timer_ms=config.latency_timer_ms)
        self.intake = JointCommandIntake(node, self.arm)
        self._states_out = node.publisher(Topic.ARM_JOINT_STATES)
        self.status = StatusPublisher(node, Topic.ARM_STATUS)
        self.counters = {"cycles": 0, "sync_read_failures": 0, "bus_watchdog_expiries": 0}
        self.faults: dict[str, str] = {}
        self.rate = RateMeter()
        self._next_health = 0.0
        self._master_ids = [j.servo_id for j in self.arm.joints]
        try:
            self.start_up()
        except (d.DynamixelError, SerialLinkError) as exc:
            self.link.close()
            raise DeviceRefused(f"setting up the servos on {config.port} failed: {exc}") from None

    # -- start-up -------------------------------------------------------------------------

    def start_up(self) -> None:
        servos = self.arm.servos
        answered = self.bus.ping_each(list(servos))
        missing = [servo_id for servo_id in servos if servo_id not in answered]
        if missing:
            listed = ", ".join(f"{i} ({servos[i][0]})" for i in missing)
            raise DeviceRefused(f"servos missing on {self.config.port}: {listed}; check power, "
                                f"cabling and ids ({self.arm.name} needs {self.arm.all_servo_ids})")
        self.bus.write_no_reply(d.write_packet(d.BROADCAST_ID, _address("torque_enable"), b"\x00"))
        for joint in self.arm.joints:
            self._configure(joint)
        # Before torque: the servos are never powered without it. This also clears the error a
        # dead predecessor's watchdog left, under which every goal below would be refused.
        self.arm_watchdog()
        self._check_watchdog_kept()
        self.set_torque(True)
        self._fed_at = time.monotonic()
        log.info("%s ready: %d joints on %s", self.arm.name, len(self.arm.joints), self.config.port)

    def _configure(self, joint: JointSpec) -> None:
        write = self.bus.write
        drive_mode = (0x01 if joint.reverse else 0) | (TIME_BASED_PROFILE if joint.time_based_profile else 0)
        write(joint.servo_id, _address("operating_mode"), bytes([POSITION_MODE]))
        write(joint.servo_id, _address("drive_mode"), bytes([drive_mode]))
        write(joint.servo_id, _address("max_position_limit"), _i32(radians_to_ticks(joint.max_rad)))
        write(joint.servo_id, _address("min_position_limit"), _i32(radians_to_ticks(joint.min_rad)))
        profile, acceleration = ((ARM_PROFILE_MS, ARM_ACCELERATION_MS) if joint.time_based_profile
                                 else (HEAD_PROFILE, HEAD_ACCELERATION))
        write(joint.servo_id, _address("profile_velocity"), _i32(profile))
        write(joint.servo_id, _address("profile_acceleration"), _i32(acceleration))

    # -- the bus watchdog -------------------------------------------------------------------

    def disarm_watchdog(self) -> None:
        """0 disarms the watchdog and clears its error, on every servo (broadcast)."""
        self.bus.write_no_reply(d.write_packet(d.BROADCAST_ID, _address("bus_watchdog"), b"\x00"))

    def arm_watchdog(self) -> None:
        """Clear the watchdog (only 0 clears its error), then set its time; shadows follow."""
        self.disarm_watchdog()
        units = bytes([self.watchdog_units])
        self.bus.sync_write(_address("bus_watchdog"), 1, {i: units for i in self._master_ids})

    def _read_watchdogs(self) -> dict[int, int]:
        raw = self.bus.sync_read(_address("bus_watchdog"), 1, self._master_ids)
        self._fed_at = time.monotonic()
        return {servo_id: _WATCHDOG_ITEM.decode(value) for servo_id, value in raw.items()}

    def _check_watchdog_kept(self) -> None:
        """A servo that does not keep the value has no watchdog: say so in every status."""
        missing = [i for i, units in self._read_watchdogs().items() if units != self.watchdog_units]
        if missing:
            self.faults["watchdog_missing"] = (
                f"servo(s) {missing} keep no bus watchdog (it needs firmware v38 or later): "
                "if this driver dies they hold their last goal")
            log.warning("%s", self.faults["watchdog_missing"])

    def _recover_watchdog(self) -> None:
        """Re-arm the servos whose watchdog ran out while this driver lived (it stalled): they
        stopped where they were and refuse goals until then. A fresh command moves them."""
        try:
            expired = [i for i, units in self._read_watchdogs().items() if units == BUS_WATCHDOG_EXPIRED]
        except d.DynamixelError:
            return  # the cyclic read reports a bus that does not answer
        if not expired:
            return
        self.arm_watchdog()
        self.counters["bus_watchdog_expiries"] += 1
        self.faults["watchdog_expired"] = (
            f"servo(s) {expired}: no instruction for {1000 * self.watchdog_s:.0f} ms, the bus "
            "watchdog stopped them where they were; re-armed, the next command moves them")
        log.warning("%s", self.faults["watchdog_expired"])

    def set_torque(self, on: bool) -> None:
        value = bytes([1 if on else 0])
        self.bus.sync_write(_address("torque_enable"), 1, {i: value for i in self._master_ids})

    # -- commands ---------------------------------------------------------------------------

    def command(self, names: tuple[str, ...], positions: tuple[float, ...], duration: float | None) -> None:
        """Move to these joint angles (rad), if the command passes the description's limits."""
        checked = self.intake.check(names, positions, duration)
        if checked is not None:
            self.move(checked)

    def move(self, checked: JointGoals) -> None:
        goals = {joint: radians_to_ticks(angle) for joint, angle in checked.angles.items()}
        # Every command sets the arm joints' profile, so a duration lasts for its own move only and
        # None (or 0) means the configured default again, never "unlimited".
        profile_ms = profile_for(checked.duration)
        timed = {j.servo_id: _i32(profile_ms) for j in goals if j.time_based_profile}
        if timed:
            self.bus.sync_write(_address("profile_velocity"), 4, timed)
        self.bus.sync_write(_address("goal_position"), 4, {j.servo_id: _i32(t) for j, t in goals.items()})
        self._fed_at = time.monotonic()
        self.faults.pop("watchdog_expired", None)  # the arm moves again

    def _take_commands(self) -> None:
        for goals in self.intake.take():
            self.move(goals)

    # -- the loop ---------------------------------------------------------------------------

    def read_states(self) -> JointStates | None:
        self._fed_at = time.monotonic()  # a read is an instruction too: it feeds the watchdog
        try:
            raw = self.bus.sync_read(STATE_ADDRESS, STATE_LENGTH, self._master_ids)
        except d.NoStatusPacketError as exc:
            self.counters["sync_read_failures"] += 1
            self.faults["no_status"] = str(exc)
            return None
        except d.StatusError as exc:
            self.counters["sync_read_failures"] += 1
            self.faults["status"] = str(exc)
            return None
        self.faults.pop("no_status", None)
        self.faults.pop("status", None)
        positions, velocities, efforts = [], [], []
        for joint in self.arm.joints:
            load, velocity, position = struct.unpack("<hii", raw[joint.servo_id])
            positions.append(ticks_to_radians(position))
            velocities.append(velocity_units_to_rad_s(velocity))
            # XM430s measure current; the XL430s' load is not a current, so 0 stands for unknown.
            efforts.append(current_units_to_amperes(load) if joint.model is ServoModel.XM430_W350 else 0.0)
        return JointStates(names=self.arm.names, positions=tuple(positions),
                           velocities=tuple(velocities), efforts=tuple(efforts))

    def _check_health(self, now: float) -> None:
        if now < self._next_health:
            return
        self._next_health = now + 1.0
        self._recover_watchdog()  # also for what the driver cannot see: packets lost on the line
        for servo_id in list(self.bus.alerts):
            try:
                error = self.bus.hardware_error(servo_id)
            except d.DynamixelError:
                continue
            name = next(j.name for j in self.arm.joints if j.servo_id == servo_id)
            flags = ", ".join(f.name.lower() for f in d.HardwareError if f & error) or "alert"
            self.faults[f"hardware_{servo_id}"] = f"servo {servo_id} ({name}): hardware error: {flags}"
        for key in [k for k in self.faults if k.startswith("hardware_")]:
            if int(key.split("_")[1]) not in self.bus.alerts:
                del self.faults[key]

    def run(self, stop: threading.Event) -> None:
        period = 1.0 / self.config.rate_hz
        next_tick = time.monotonic()
        while not stop.is_set():
            if time.monotonic() - self._fed_at >= WATCHDOG_SUSPECT_FRACTION * self.watchdog_s:
                self._recover_watchdog()  # before any command: it would be refused
            self._take_commands()
            states = self.read_states()
            now = time.monotonic()
            if states is not None:
                self._states_out.publish(states)
                self.counters["cycles"] += 1
                self.rate.tick(now)
            self._check_health(now)
            self._publish_status(now)
            next_tick += period
            delay = next_tick - time.monotonic()
            if delay > 0:
                stop.wait(delay)
            else:
                next_tick = time.monotonic()

    def _publish_status(self, now: float, force: bool = False) -> None:
        self.status.publish(now, lambda: DriverStatus(
            driver="arm", state=DriverState.DEGRADED if self.faults else DriverState.RUNNING,
            rate_hz=self.rate.rate_hz(now), counters={
                **self.counters, "retries": self.bus.stats.retries, **joint_intake_counters(self.intake)},
            faults=tuple(self.faults.values()), detail=self.intake.last_rejection), force)

    def shutdown(self) -> None:
        """Sleep pose, then torque off; the servos must not drop the arm where it stands. The
        watchdog is re-armed first (an expired one refuses the sleep pose) and guards the move to
        it; with torque off it is disarmed, as other tools expect the servos."""
        try:
            self.arm_watchdog()
            sleep = {j.servo_id: _i32(radians_to_ticks(j.sleep_rad)) for j in self.arm.joints}
            self.bus.sync_write(_address("goal_position"), 4, sleep)
            deadline = time.monotonic() + SLEEP_TIMEOUT_S
            while time.monotonic() < deadline:
                states = self.read_states()
                if states and all(abs(p - j.sleep_rad) < 0.05
                                  for p, j in zip(states.positions, self.arm.joints, strict=True)):
                    break
                time.sleep(0.05)
            self.set_torque(False)
            self.disarm_watchdog()
        except (d.DynamixelError, SerialLinkError) as exc:
            log.warning("arm shutdown incomplete: %s", exc)
        self._publish_status(time.monotonic(), force=True)
        self.link.close()
