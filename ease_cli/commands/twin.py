"""`ease twin`: the pybullet digital twin alone, on the drivers' topics."""

from __future__ import annotations

import argparse
import math
import re
import threading
from pathlib import Path

from ease_cli.options import BusOptions, UsageError, add_scenario_options, parse_actions, scenario_of
from firmware_bridge.bus.node import Node


def _size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"(\d+)x(\d+)", text)
    if not match or not (16 <= int(match[1]) <= 1920 and 16 <= int(match[2]) <= 1080):
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT like 224x224 or 640x480, not {text!r}")
    return int(match[1]), int(match[2])


def _radians(degrees: str) -> float:
    return math.radians(float(degrees))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_options(parser)
    parser.add_argument("--seed", type=int, default=0, help="the same seed repeats the same episode")
    parser.add_argument("--size", type=_size, default=(224, 224), help="camera WIDTHxHEIGHT (224x224)")
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--lockstep", action="store_true",
                        help="advance one frame per velocity command instead of in real time")
    parser.add_argument("--duration", type=float, help="stop after this many simulated seconds")
    parser.add_argument("--hold-people", action="store_true",
                        help="the people stand still until the first velocity command, so a slow-starting "
                             "agent begins with the episode (what `ease sim` uses)")
    parser.add_argument("--clutter-scale", type=float, help="scale the scenario's clutter")
    parser.add_argument("--distractors", type=int, help="number of distractor people")
    parser.add_argument("--target-bearing", type=_radians, metavar="DEG",
                        help="start the target person at this bearing (degrees, left positive)")
    parser.add_argument("--target-heading", type=_radians, metavar="DEG",
                        help="the way the target faces at the start (degrees; the robot faces 0)")
    parser.add_argument("--target-actions", type=parse_actions, metavar="A,B",
                        help="the target's repertoire, e.g. walk or stop,wave (default: every action)")
    parser.add_argument("--devices", action="store_true",
                        help="back emulated Kobuki and Dynamixel firmware with the physics, for "
                             "`ease drive --config configs/twin_devices.toml`")
    parser.add_argument("--kobuki-link", type=Path, default=Path("/tmp/ease-twin/kobuki"),
                        help="device path of the emulated Kobuki in --devices mode")
    parser.add_argument("--dynamixel-link", type=Path, default=Path("/tmp/ease-twin/ttyDXL"),
                        help="device path of the emulated Dynamixel bus in --devices mode")


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    from sim_twin.node import TwinConfig, TwinNode
    from sim_twin.world import WorldConfig

    if args.devices and args.lockstep:
        raise UsageError("--lockstep cannot go with --devices: the drivers run in real time")
    if args.hold_people and args.lockstep:
        raise UsageError("--hold-people is for real time: a lock-step twin waits for the first "
                         "command anyway")
    scenario = scenario_of(args.scenario, args.scenario_file)
    width, height = args.size
    world = WorldConfig(scenario=scenario, seed=args.seed, width=width, height=height,
                        clutter_scale=args.clutter_scale, distractors=args.distractors,
                        target_bearing=args.target_bearing, target_heading=args.target_heading,
                        target_actions=args.target_actions)
    config = TwinConfig(world=world,
                        fps=args.fps, lockstep=args.lockstep, hold_people_until_command=args.hold_people,
                        kobuki_link=args.kobuki_link if args.devices else None,
                        dynamixel_link=args.dynamixel_link if args.devices else None)
    stop = threading.Event()
    with Node("twin", robot=bus.robot, profile=bus.session_profile()) as node:
        twin = TwinNode(node, config)
        mode = "lock-step" if args.lockstep else "real time"
        if args.hold_people:
            mode += ", people still until the first velocity command"
        if args.devices:
            mode += f", devices on {args.kobuki_link} and {args.dynamixel_link}"
        name = scenario if isinstance(scenario, str) else f"{scenario.name} ({args.scenario_file})"
        print(f"ease twin: {name} (seed {args.seed}) at {width}x{height}, {mode}; Ctrl-C stops",
              flush=True)
        try:
            twin.run(stop, args.duration)
        except KeyboardInterrupt:
            pass
        finally:
            twin.close()
        print(f"ease twin: {twin.frames} frames in {twin.world.time:.1f} simulated seconds", flush=True)
    return 0
