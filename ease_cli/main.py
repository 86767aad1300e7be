"""`ease`: one entry point, one subcommand per job; each long-running node is its own process."""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType

from ease_cli.commands import (
    agent,
    bench,
    certs,
    doctor,
    drive,
    echo,
    estop,
    eval,
    pretrain,
    record,
    replay,
    review,
    router,
    sim,
    topics,
    train,
    twin,
)
from ease_cli.options import (
    BusOptions,
    UsageError,
    add_common_options,
    bus_options,
    configure_logging,
    load_config,
)
from firmware_bridge.bus.profiles import ProfileError
from firmware_bridge.parent_watch import die_with_supervisor


@dataclass(frozen=True)
class Subcommand:
    name: str
    help: str
    module: ModuleType


SUBCOMMANDS = (
    Subcommand("sim", "run the twin and the agent together: an episode, recorded and scored", module=sim),
    Subcommand("drive", "start the LoCoBot drivers (or the emulated robot) from a config", module=drive),
    Subcommand("doctor", "check the robot's devices, bus and clocks before driving it", module=doctor),
    Subcommand("agent", "run the EASE agent against whatever publishes the topics", module=agent),
    Subcommand("twin", "run the pybullet digital twin alone, on the drivers' topics", module=twin),
    Subcommand("pretrain", "pretrain the encoder on labelled twin renders (no ImageNet download)",
               module=pretrain),
    Subcommand("train", "learn the policy in the twin", module=train),
    Subcommand("eval", "score policies against the paper's metrics and baselines", module=eval),
    Subcommand("record", "record the bus to MCAP (or salvage an interrupted recording)", module=record),
    Subcommand("replay", "play a recording back onto the bus", module=replay),
    Subcommand("review", "open a session in Rerun (.rrd, or .mcap converted)", module=review),
    Subcommand("topics", "print the topic registry", module=topics),
    Subcommand("echo", "print the messages of one topic", module=echo),
    Subcommand("estop", "engage or release the emergency stop (the operator's)", module=estop),
    Subcommand("bench", "run the benchmark suite against its baselines", module=bench),
    Subcommand("router", "run the robot's Zenoh router (robot profile: TLS, passwords, access control)",
               module=router),
    Subcommand("certs", "make the robot profile's CA, certificates, passwords and config files",
               module=certs),
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ease",
        description="LoCoBot driver stack, digital twin and EASE agent over Eclipse Zenoh.",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for sub in SUBCOMMANDS:
        sub_parser = commands.add_parser(sub.name, help=sub.help, description=sub.help)
        sub.module.add_arguments(sub_parser)
        add_common_options(sub_parser)
    return parser


def _run(args: argparse.Namespace) -> int:
    sub = next(s for s in SUBCOMMANDS if s.name == args.command)
    config = load_config(args.config)
    configure_logging(args, config)
    bus: BusOptions = bus_options(args, config)
    handler: Callable[[argparse.Namespace, BusOptions], int] = sub.module.run
    return handler(args, bus)


def main(argv: list[str] | None = None) -> int:
    die_with_supervisor()
    args = build_parser().parse_args(argv)
    # SIGTERM ends a node the way Ctrl-C does, so it leaves the bus cleanly. SIGINT is set
    # explicitly too: a process started in the background by a non-interactive shell inherits
    # SIGINT as ignored, and Python then leaves it so; Ctrl-C and supervisors must still stop it.
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return _run(args)
    except (UsageError, ProfileError) as exc:
        print(f"ease {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
