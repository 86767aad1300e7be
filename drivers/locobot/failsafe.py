"""What the supervisor does at a device when its driver has died: the stop the driver can no
longer send.

- A Kobuki keeps its last Base Control command (assume it does not stop by itself,
  `shared/reference/hardware.md`), so a driver killed mid-motion leaves the base driving; the
  driver's own watchdog died with it. The dead driver's port is free again (the kernel closed
  its descriptor): the supervisor opens it, sends zero Base Control a few times and lets go.
- CiA 402 wheel drives likewise keep their last target velocity: the supervisor opens the CAN
  bus itself and sends both drives the controlword quick stop.
- The arm's servos stop by themselves: the driver arms their Bus Watchdog, which runs out 300 ms
  after the driver's last instruction. Nothing is sent: torque off would drop the arm, a "hold"
  goal would only feed the watchdog again (and one that ran out refuses goals anyway), and the
  watchdog works even when no process on the host is left, this one included.

`ease drive` notices the exit within milliseconds, calls `make_safe`, and only then restarts
the driver.
"""

from __future__ import annotations

import time

from drivers.locobot.config import (
    KOBUKI_UDEV_HINT,
    ArmConfig,
    CanopenBaseConfig,
    DriveConfig,
    KobukiBaseConfig,
)
from firmware_bridge.links.serial import SerialConfig, SerialLink, SerialLinkError
from firmware_bridge.protocols import kobuki as k
from firmware_bridge.protocols.dynamixel.control_table import BUS_WATCHDOG_UNIT_S
from robot_core.description import ARMS, bus_watchdog_units

#: Zero commands sent, 20 ms apart, in case one is lost on the line.
STOP_REPEATS = 3
#: How long the drives' answers to the quick stop are awaited. A drive on the bus answers within
#: a millisecond or two; the wait only confirms a command that has already gone out, and the
#: supervisor sees no other driver's exit meanwhile.
QUICK_STOP_ANSWER_S = 0.1


def send_kobuki_stop(link: SerialLink) -> None:
    """Zero Base Control, STOP_REPEATS times (raises SerialLinkError if the link fails)."""
    stop = k.encode(k.BaseControl(0, 0))
    for index in range(STOP_REPEATS):
        link.write(stop)
        if index < STOP_REPEATS - 1:
            time.sleep(0.02)


def stop_kobuki_base(config: KobukiBaseConfig) -> str:
    try:
        with SerialLink(SerialConfig(config.port, config.baud, udev_hint=KOBUKI_UDEV_HINT)) as link:
            send_kobuki_stop(link)
    except SerialLinkError as exc:
        return f"could not send the stop ({exc})"
    return f"zero Base Control sent on {config.port}"


def _describe_quick_stop(config: CanopenBaseConfig, answers: dict[int, str]) -> str:
    nodes = (config.left_node, config.right_node)
    said = [f"{n} {answers[n]}" for n in nodes if n in answers]
    silent = [str(n) for n in nodes if n not in answers]
    if silent:
        said.append(f"no answer{' from ' + ', '.join(silent) if said else ''} "
                    f"within {1000 * QUICK_STOP_ANSWER_S:.0f} ms")
    text = (f"CiA 402 quick stop sent to wheel drives {nodes[0]} and {nodes[1]} on "
            f"{config.interface} {config.channel}: {', '.join(said)}")
    if silent and config.interface == "virtual":
        # Not a fault: python-can's virtual channel never leaves a process, and emulated drives
        # run inside their driver's, so they ended with it.
        text += " (a virtual channel reaches only this process: emulated drives ended with their driver)"
    return text


def stop_canopen_base(config: CanopenBaseConfig) -> str:
    """Quick stop to both wheel drives, on a bus of the supervisor's own (the dead driver's
    socket is gone; a CAN bus takes any number of them). python-can and canopen are imported
    here, not with the module: every `ease` command loads this module (they took 70 ms of its 156)."""
    import can

    from firmware_bridge.links.can import CanConfig, CanLinkError, open_bus
    from firmware_bridge.protocols import cia402

    try:
        bus = open_bus(CanConfig(config.interface, config.channel))
    except CanLinkError as exc:
        return f"could not send the quick stop ({exc})"
    try:
        answers = cia402.send_quick_stop(bus, (config.left_node, config.right_node), QUICK_STOP_ANSWER_S)
    except (can.CanError, OSError) as exc:
        return f"could not send the quick stop on {config.interface} {config.channel} ({exc})"
    finally:
        bus.shutdown()
    return _describe_quick_stop(config, answers)


def stop_base(config: KobukiBaseConfig | CanopenBaseConfig) -> str:
    """Stop the base at its device; what was done, for the supervisor's message."""
    if isinstance(config, CanopenBaseConfig):
        return stop_canopen_base(config)
    return stop_kobuki_base(config)


def arm_failsafe(config: ArmConfig) -> str:
    """Nothing to send: the servos' own watchdog stops them (the module's docstring says why)."""
    watchdog_ms = 1000 * BUS_WATCHDOG_UNIT_S * bus_watchdog_units(ARMS[config.model], config.rate_hz)
    return (f"nothing sent: the servos' bus watchdog stops them {watchdog_ms:.0f} ms after the "
            "driver's last instruction")


def make_safe(name: str, config: DriveConfig) -> str | None:
    """Make the device of dead driver `name` safe; what was done, or None for a driver whose
    device needs nothing (the camera) or that is not configured."""
    if name == "base" and config.base is not None:
        return stop_base(config.base)
    if name == "arm" and config.arm is not None:
        return arm_failsafe(config.arm)
    return None
