"""`ease topics`: the registry, as a table or as JSON."""

from __future__ import annotations

import argparse
import json

from ease_cli.options import BusOptions
from firmware_bridge.bus.describe import registry_as_dicts, registry_table


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the registry as JSON")


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    if args.json:
        print(json.dumps(registry_as_dicts(bus.robot), indent=2))
    else:
        print(registry_table(bus.robot))
    return 0
