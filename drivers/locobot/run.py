"""One driver as its own process: `python -m drivers.locobot.run DRIVER --config FILE`.

DRIVER is `base`, `arm` or `camera`. `ease drive` starts one of these per configured driver
(and the emulated firmware, `emulators.run`, before them for an [emulator]-enabled config). Each
joins the bus with a liveliness token, stops safely on SIGINT or SIGTERM, and exits with 0 after
a clean stop, 2 for a config it cannot use, 3 when its device refuses to work (and says why).
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from drivers.locobot.config import (
    CanopenBaseConfig,
    ConfigError,
    DriveConfig,
    parse_drive_config,
    read_config,
)
from drivers.locobot.errors import DeviceRefused
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.options import BusOptions, BusOptionsError, add_bus_options, bus_options
from firmware_bridge.bus.profiles import ProfileError
from firmware_bridge.parent_watch import die_with_supervisor, stop_within, watch_supervisor
from firmware_bridge.stop_signals import call_on_stop_signals

EXIT_CONFIG, EXIT_DEVICE = 2, 3
#: A stop (the device made safe, the bus left) still going this long is stuck: the process ends
#: with its stacks printed. Below `ease drive`'s 15-s wait, so a supervisor sees the stacks, and
#: above the slowest clean stop (the arm's 3-s move to its sleep pose, a 3-s bus close).
STOP_DEADLINE_S = 10.0
log = logging.getLogger("drivers.locobot")


class Driver(Protocol):
    """What the runner needs of a driver: it runs until `stop` is set, then makes its device safe.
    Its constructor (a `DriverFactory`) raises `DeviceRefused` when the device will not work."""

    def run(self, stop: threading.Event) -> None: ...

    def shutdown(self) -> None: ...


DriverFactory = Callable[[Node, DriveConfig], Driver]


def _base(node: Node, config: DriveConfig) -> Driver:
    # Imported when chosen: a camera-only computer need not load CANopen, nor the base OpenCV.
    if isinstance(config.base, CanopenBaseConfig):
        from drivers.locobot.base_canopen import CanopenBaseDriver

        return CanopenBaseDriver(node, config.base)
    from drivers.locobot.base_kobuki import KobukiBaseDriver

    return KobukiBaseDriver(node, config.base)  # type: ignore[arg-type]


def _arm(node: Node, config: DriveConfig) -> Driver:
    from drivers.locobot.arm import ArmDriver

    return ArmDriver(node, config.arm)  # type: ignore[arg-type]


def _camera(node: Node, config: DriveConfig) -> Driver:
    from drivers.locobot.camera import CameraDriver

    return CameraDriver(node, config.camera)  # type: ignore[arg-type]


#: Every driver by the name `ease drive` and the config's table use.
DRIVERS: dict[str, DriverFactory] = {"base": _base, "arm": _arm, "camera": _camera}


class UnusableConfig(Exception):
    """The config (or the bus options) cannot be used: exit 2 with this message."""


def parse_arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m drivers.locobot.run")
    parser.add_argument("driver", choices=sorted(DRIVERS))
    parser.add_argument("--config", type=Path, required=True)
    parser.add_argument("--log-level", default="info")
    add_bus_options(parser)
    return parser.parse_args(argv)


def load(args: argparse.Namespace) -> tuple[DriveConfig, BusOptions]:
    """The drivers' config and the bus options (the config's [bus] table, then what `ease drive`
    passed on: the same bus as `ease drive`), or UnusableConfig saying why not."""
    try:
        table = read_config(args.config)
        config = parse_drive_config(table)
        bus = bus_options(args, table, args.config)
    except (ConfigError, BusOptionsError) as exc:
        raise UnusableConfig(str(exc)) from None
    if getattr(config, args.driver) is None:
        raise UnusableConfig(f"{args.config} has no [{args.driver}] section")
    return config, bus


def main(argv: list[str] | None = None) -> int:
    supervisor = die_with_supervisor()
    args = parse_arguments(argv)
    logging.basicConfig(level=args.log_level.upper(),
                        format=f"%(asctime)s {args.driver} %(levelname)s: %(message)s")
    try:
        config, bus = load(args)
        profile = bus.session_profile()
    except (UnusableConfig, ProfileError) as exc:
        print(f"{args.driver}: {exc}", file=sys.stderr)
        return EXIT_CONFIG

    stop = threading.Event()

    def begin_stop() -> None:
        stop.set()
        stop_within(STOP_DEADLINE_S)

    call_on_stop_signals(begin_stop)  # not from a signal handler: Event.set takes a lock
    if supervisor is not None:  # the kernel's SIGTERM on the supervisor's death, and a backstop
        watch_supervisor(supervisor, begin_stop)
    with Node(f"{args.driver}_driver", robot=bus.robot, profile=profile) as node:
        try:
            driver = DRIVERS[args.driver](node, config)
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


if __name__ == "__main__":
    sys.exit(main())
