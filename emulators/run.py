"""The emulated robot as its own process: `python -m emulators.run --kobuki PATH --dynamixel PATH ...`.

`ease drive` starts it, for a config whose [emulator] is enabled, before the drivers, with the
device paths of that config. It joins the bus only to be seen (its liveliness token
`emulated_robot`); it prints `ready` once every device is up, stops on SIGINT or SIGTERM, and
exits with 2 for arguments it cannot use. It loads no pybullet, gymnasium or torch.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from pathlib import Path

from emulators.robot import CameraClip, EmulatedRobot, EmulatedRobotConfig
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.options import BusOptionsError, add_bus_options, bus_options
from firmware_bridge.bus.profiles import ProfileError
from firmware_bridge.parent_watch import die_with_supervisor, watch_supervisor
from firmware_bridge.stop_signals import call_on_stop_signals

EXIT_ARGUMENTS = 2
NODE_NAME = "emulated_robot"


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"a size is WIDTHxHEIGHT, got {text!r}") from None
    return width, height


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m emulators.run", description=__doc__.splitlines()[0])
    p.add_argument("--kobuki", type=Path, help="emulate a Kobuki on this device path")
    p.add_argument("--dynamixel", type=Path, help="emulate the arm's servo bus on this device path")
    p.add_argument("--arm-model", default="locobot_wx250s")
    p.add_argument("--missing-servo", type=int, action="append", default=[], metavar="ID",
                   help="leave this servo id off the bus (fault injection; repeatable)")
    p.add_argument("--camera-clip", type=Path, help="write a test clip here when it does not exist")
    p.add_argument("--camera-size", type=_size, default=(224, 224), metavar="WxH")
    p.add_argument("--camera-fps", type=float, default=30.0)
    p.add_argument("--log-level", default="info")
    add_bus_options(p)
    return p


def config_of(args: argparse.Namespace) -> EmulatedRobotConfig:
    clip = None
    if args.camera_clip is not None:
        clip = CameraClip(args.camera_clip, *args.camera_size, args.camera_fps)
    return EmulatedRobotConfig(kobuki_link=args.kobuki, dynamixel_link=args.dynamixel,
                               arm_model=args.arm_model, clip=clip,
                               missing_servo_ids=tuple(args.missing_servo))


def main(argv: list[str] | None = None) -> int:
    supervisor = die_with_supervisor()
    args = parser().parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(),
                        format="%(asctime)s emulator %(levelname)s: %(message)s")
    try:
        bus = bus_options(args, {}, None)
        # A router that is not there, or refused certificates, is said in one line, exit 2.
        node = Node(NODE_NAME, robot=bus.robot, profile=bus.session_profile())
    except (BusOptionsError, ProfileError) as exc:
        print(f"emulator: {exc}", file=sys.stderr)
        return EXIT_ARGUMENTS
    stop = threading.Event()
    call_on_stop_signals(stop.set)
    if supervisor is not None:
        watch_supervisor(supervisor, stop.set)
    with node:
        robot = EmulatedRobot(config_of(args))
        try:
            robot.run(stop)
        finally:
            robot.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
