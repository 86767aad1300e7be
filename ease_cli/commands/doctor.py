"""`ease doctor --config FILE`: bringing up the real robot, every check in one command.

The bus on the config's profile (router, certificates), the serial ports (present, permitted,
free), the Kobuki's versions, a Dynamixel scan against the robot description (missing, extra and
wrong-model ids; the rate the servos answer at when it is not the configured one), the camera at
its size and rate, the CAN interface and its drives, and the clock offset to the drivers' machine.
Run it before `ease drive` (the drivers hold the ports). Exit 0 when nothing failed, 1 otherwise;
`--json` for scripts.
"""

from __future__ import annotations

import argparse
import sys

from drivers.doctor.checks import run_checks
from drivers.doctor.findings import as_json, as_text, ok
from drivers.locobot.config import ConfigError, load_drive_config
from ease_cli import children
from ease_cli.commands import drive
from ease_cli.emulated_can import emulated_drives
from ease_cli.options import BusOptions, UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the findings as JSON, nothing else")


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    if args.config is None:
        raise UsageError("--config FILE is needed: the robot's drivers config (configs/locobot_wx250s.toml)")
    try:
        config = load_drive_config(args.config)
    except ConfigError as exc:
        raise UsageError(str(exc)) from None
    if not args.json:
        print(f"ease doctor: checking {args.config}", flush=True)
    # An [emulator]-enabled config is checked against the emulated robot, as `ease drive` runs it:
    # the serial devices in their own process, CiA 402 drives on virtual CAN in this one.
    emulator = drive.spawn_emulator(config, bus) if config.emulator.enabled else None
    try:
        if emulator is not None:
            emulator.wait_ready(drive.READY_TIMEOUT_S, "the emulated robot")
        with emulated_drives(config):
            findings = run_checks(config, bus, None if args.json else lambda f: print(f.line(), flush=True))
    finally:
        if emulator is not None:
            children.stop([emulator], drive.STOP_TIMEOUT_S, "ease doctor")
    if args.json:
        print(as_json(findings))
    else:
        print(as_text(findings).splitlines()[-1])
    sys.stdout.flush()
    return 0 if ok(findings) else 1
