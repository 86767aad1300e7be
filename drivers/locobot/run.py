"""One driver as its own process: `python -m drivers.locobot.run DRIVER --config FILE`.

DRIVER is `base`, `arm`, `camera` or `emulator` (the emulated firmware for a config whose
[emulator] is enabled). `ease drive` starts one of these per configured driver. Each joins the
bus with a liveliness token, stops safely on SIGINT or SIGTERM, and exits with 0 after a clean
stop, 2 for a config it cannot use, 3 when its device refuses to work (and says why).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

from drivers.locobot.config import ConfigError, DriveConfig, parse_drive_config, read_config
from drivers.locobot.errors import DeviceRefused
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.options import BusOptionsError, add_bus_options, bus_options
from firmware_bridge.bus.profiles import ProfileError
from firmware_bridge.parent_watch import die_with_supervisor, stop_within, watch_supervisor
from firmware_bridge.stop_signals import call_on_stop_signals

EXIT_CONFIG, EXIT_DEVICE = 2, 3
#: A stop (the device made safe, the bus left) still going this long is stuck: the process ends
#: with its stacks printed. Below `ease drive`'s 15-s wait, so a supervisor sees the stacks, and
#: above the slowest clean stop (the arm's 3-s move to its sleep pose, a 3-s bus close).
STOP_DEADLINE_S = 10.0
DRIVERS = ("base", "arm", "camera", "emulator")
log = logging.getLogger("drivers.locobot")


def _make_driver(name: str, node: Node, config: DriveConfig):  # type: ignore[no-untyped-def]
    if name == "base":
        from drivers.locobot.config import CanopenBaseConfig

        if isinstance(config.base, CanopenBaseConfig):
            from drivers.locobot.base_canopen import CanopenBaseDriver

            return CanopenBaseDriver(node, config.base)
        from drivers.locobot.base_kobuki import KobukiBaseDriver

        return KobukiBaseDriver(node, config.base)  # type: ignore[arg-type]
    if name == "arm":
        from drivers.locobot.arm import ArmDriver

        return ArmDriver(node, config.arm)  # type: ignore[arg-type]
    if name == "camera":
        from drivers.locobot.camera import CameraDriver

        return CameraDriver(node, config.camera)  # type: ignore[arg-type]
    from drivers.locobot.emulated_robot import EmulatedRobot

    return EmulatedRobot(config)


def main(argv: list[str] | None = None) -> int:
    supervisor = die_with_supervisor()
    parser = argparse.ArgumentParser(prog="python -m drivers.locobot.run")
    parser.add_argument("driver", choices=DRIVERS)
    parser.add_argument("--config", type=Path, required=True)
    parser.add_argument("--log-level", default="info")
    add_bus_options(parser)
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(),
                        format=f"%(asctime)s {args.driver} %(levelname)s: %(message)s")
    try:
        table = read_config(args.config)
        config = parse_drive_config(table)
        if args.driver != "emulator" and getattr(config, args.driver) is None:
            raise ConfigError(f"{args.config} has no [{args.driver}] section")
        # The same bus as `ease drive` (its [bus] table, then what `ease drive` passed on).
        bus = bus_options(args, table, args.config)
        profile = bus.session_profile()
    except (ConfigError, BusOptionsError, ProfileError) as exc:
        print(f"{args.driver}: {exc}", file=sys.stderr)
        return EXIT_CONFIG

    stop = threading.Event()

    def begin_stop() -> None:
        stop.set()
        stop_within(STOP_DEADLINE_S)

    call_on_stop_signals(begin_stop)  # not from a signal handler: Event.set takes a lock
    if supervisor is not None:  # the kernel's SIGTERM on the supervisor's death, and a backstop
        watch_supervisor(supervisor, begin_stop)
    with Node(f"{args.driver}_driver" if args.driver != "emulator" else "emulated_robot",
              robot=bus.robot, profile=profile) as node, _in_process_emulation(args.driver, config):
        try:
            driver = _make_driver(args.driver, node, config)
        except DeviceRefused as exc:
            print(f"{args.driver}: {exc}", file=sys.stderr)
            return EXIT_DEVICE
        try:
            driver.run(stop)
        except DeviceRefused as exc:
            print(f"{args.driver}: {exc}", file=sys.stderr)
            return EXIT_DEVICE
        finally:
            driver.shutdown()
    return 0


@contextlib.contextmanager
def _in_process_emulation(driver: str, config: DriveConfig) -> Iterator[None]:
    """Emulated CiA 402 drives for an emulated CANopen base: python-can's virtual channel only
    reaches within one process, so they run beside the base driver."""
    from drivers.locobot.config import CanopenBaseConfig

    base = config.base
    if not (driver == "base" and config.emulator.enabled and isinstance(base, CanopenBaseConfig)
            and base.interface == "virtual"):
        yield
        return
    from sim_twin.firmware.virtual_cia402 import VirtualDriveBus

    with VirtualDriveBus(base.channel, (base.left_node, base.right_node)):
        yield


if __name__ == "__main__":
    sys.exit(main())
