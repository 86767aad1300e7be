"""`ease drive --config FILE`: the LoCoBot drivers named in a config, each its own process.

The config is the TOML file of the common `--config` option: its [bus] table sets the bus
options, and [base], [arm], [camera] and [emulator] the drivers (drivers/locobot/config.py).

With an [emulator]-enabled config the emulated firmware starts first, so the whole driver
stack runs with nothing real. A status line per driver is printed every second. Ctrl-C (or
SIGTERM) stops everything safely: each driver stops its device (base stopped, arm to its sleep
pose, torque off) before it exits.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from drivers.locobot import failsafe
from drivers.locobot.config import ConfigError, DriveConfig, KobukiBaseConfig, load_drive_config
from drivers.locobot.run import EXIT_CONFIG
from ease_cli import children
from ease_cli.emulated_can import needs_emulated_drives
from ease_cli.options import BusOptions, UsageError
from firmware_bridge.bus.describe import format_rate
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

STOP_TIMEOUT_S = 15.0
READY_TIMEOUT_S = 30.0
#: How often the supervisor looks for a driver that exited: the base is stopped at its device
#: this soon after its driver died (the driver's own 0.5-s watchdog died with it). The arm needs
#: nothing from here: its servos' bus watchdog stops them (drivers/locobot/failsafe.py).
POLL_S = 0.02
#: A dead driver is restarted after this long, doubling each time up to the most.
RESTART_FIRST_S, RESTART_MOST_S = 1.0, 30.0
STATUS_TOPICS = {"base": Topic.BASE_STATUS, "arm": Topic.ARM_STATUS, "camera": Topic.CAMERA_STATUS}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, help="stop after this many seconds")
    parser.add_argument("--quiet", action="store_true", help="no status lines")


def _spawn(name: str, path: Path, config: DriveConfig, bus: BusOptions) -> children.Child:
    # An emulated CANopen base needs its drives in its own process (virtual CAN is per process).
    emulated_can = name == "base" and needs_emulated_drives(config)
    module = "ease_cli.emulated_can" if emulated_can else "drivers.locobot.run"
    command = [sys.executable, "-m", module, name, "--config", str(path),
               "--log-level", "warning", *children.bus_arguments(bus)]
    return children.spawn(name, command)


def emulator_arguments(config: DriveConfig) -> list[str]:
    """`emulators.run`'s options for the devices a config names: each on its configured path."""
    arguments: list[str] = []
    if isinstance(config.base, KobukiBaseConfig):
        arguments += ["--kobuki", str(config.base.port)]
    if config.arm is not None:
        arguments += ["--dynamixel", str(config.arm.port), "--arm-model", config.arm.model]
    camera = config.camera
    if camera is not None and isinstance(camera.source, str) and not camera.source.startswith("/dev/"):
        arguments += ["--camera-clip", camera.source, "--camera-size", f"{camera.width}x{camera.height}",
                      "--camera-fps", str(camera.fps)]
    return arguments


def spawn_emulator(config: DriveConfig, bus: BusOptions) -> children.Child:
    command = [sys.executable, "-m", "emulators.run", *emulator_arguments(config), "--log-level", "warning",
               *children.bus_arguments(bus)]
    return children.spawn("emulator", command)


def _status_line(name: str, status: object | None) -> str:
    if status is None:
        return f"{name:<7} waiting for status"
    message = status.message  # type: ignore[attr-defined]
    if name == "base":
        state = message.link.value
        detail = f"estop {'LATCHED' if message.estop_latched else 'off'}"
    else:
        state = message.state.value
        detail = format_rate(round(message.rate_hz, 1))
    faults = f" | {len(message.faults)} fault(s): {message.faults[0]}" if message.faults else ""
    return f"{name:<7} {state:<12} {detail}{faults}"


def _stop_all(drivers: list[children.Child]) -> None:
    """Drivers first (they still need their devices to stop safely), the emulated robot last."""
    children.stop([d for d in drivers if d.name != "emulator"], STOP_TIMEOUT_S, "ease drive")
    children.stop([d for d in drivers if d.name == "emulator"], STOP_TIMEOUT_S, "ease drive")


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    if args.config is None:
        raise UsageError("--config FILE is needed: the drivers config, e.g. configs/emulated.toml "
                         "(no hardware) or configs/locobot_wx250s.toml")
    try:
        config: DriveConfig = load_drive_config(args.config)
    except ConfigError as exc:
        raise UsageError(str(exc)) from None
    names = [n for n in ("base", "arm", "camera") if getattr(config, n) is not None]
    if not names:
        raise UsageError(f"{args.config} names no driver ([base], [arm] or [camera])")
    drivers: list[children.Child] = []
    try:
        if config.emulator.enabled:
            emulator = spawn_emulator(config, bus)
            drivers.append(emulator)
            emulator.wait_ready(READY_TIMEOUT_S, "the emulated robot")
        drivers += [_spawn(name, args.config, config, bus) for name in names]
        print(f"ease drive: started {', '.join(names)}"
              f"{' against the emulated robot' if config.emulator.enabled else ''}; Ctrl-C stops",
              flush=True)
        _supervise(drivers, names, bus, args, config)
    except KeyboardInterrupt:
        pass
    finally:
        print("ease drive: stopping (base stopped, arm to its sleep pose)", flush=True)
        _stop_all(drivers)
    failed = [d for d in drivers if d.process.returncode not in (0, -15)]
    for driver in failed:
        print(f"ease drive: {driver.name} exited with {driver.process.returncode}", file=sys.stderr)
    return 1 if failed else 0


def _supervise(drivers: list[children.Child], names: list[str], bus: BusOptions,
               args: argparse.Namespace, config: DriveConfig) -> None:
    """Status lines each second; a driver's exit is seen within POLL_S: its device is made safe
    (the base stopped at the device; for the arm, its servos' own watchdog:
    `drivers/locobot/failsafe.py`) and it is restarted with back-off, unless its config cannot
    work (exit 2) or it is the emulated robot."""
    deadline = time.monotonic() + args.duration if args.duration else None
    backoff = dict.fromkeys(names, RESTART_FIRST_S)
    restarts: dict[str, float] = {}  # driver name -> when to start it again
    with Node("drive_supervisor", robot=bus.robot, profile=bus.session_profile(), announce=False) as node:
        statuses = {name: node.subscribe(STATUS_TOPICS[name], newest_only=True) for name in names}
        latest: dict[str, object | None] = dict.fromkeys(names)
        next_status = time.monotonic() + 1.0
        while deadline is None or time.monotonic() < deadline:
            time.sleep(POLL_S)
            now = time.monotonic()
            for driver in drivers:
                if driver.process.poll() is None or driver.reported:
                    continue
                driver.reported = True
                restart = driver.name != "emulator" and driver.process.returncode != EXIT_CONFIG
                _report_exit(driver, config, backoff.get(driver.name) if restart else None)
                if restart:
                    restarts[driver.name] = now + backoff[driver.name]
            for name, due in list(restarts.items()):
                if now >= due:
                    del restarts[name]
                    index = next(i for i, d in enumerate(drivers) if d.name == name)
                    drivers[index] = _spawn(name, args.config, config, bus)
                    backoff[name] = min(RESTART_MOST_S, 2 * backoff[name])
                    print(f"ease drive: {name} restarted", file=sys.stderr, flush=True)
            if not restarts and all(d.process.poll() is not None for d in drivers):
                return
            if now >= next_status:
                next_status = now + 1.0
                for name, subscription in statuses.items():
                    latest[name] = subscription.recv(timeout=0) or latest[name]
                if not args.quiet:
                    print("\n".join(_status_line(n, latest[n]) for n in names), flush=True)


def _report_exit(driver: children.Child, config: DriveConfig, restart_in: float | None) -> None:
    """Say that a driver stopped; first make its device safe (the base stopped at the device)."""
    seen = time.monotonic()
    action = failsafe.make_safe(driver.name, config)
    done = f"; {action}" if action else ""
    if action and driver.name == "base":  # the device the supervisor itself stops: how soon
        done += f" {1000 * (time.monotonic() - seen):.0f} ms after its exit was seen"
    then = f"; restarting in {restart_in:g} s" if restart_in is not None else ""
    print(f"ease drive: {driver.name} stopped (exit {driver.process.returncode}): "
          f"{' / '.join(driver.errors[-2:])}{done}{then}", file=sys.stderr, flush=True)
