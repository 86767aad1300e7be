"""`ease router`: the robot's Zenoh router, the one door to its bus on the robot profile: TLS with
client certificates and/or user names and passwords, and access control built from the topic
registry (default deny). Its settings come from a config file's [router] table (`ease certs`
writes one). Each tls/ endpoint is served through the router's gate, which hands a connection to
Zenoh only once it has sent a TLS ClientHello (firmware_bridge/bus/router.py)."""

from __future__ import annotations

import argparse
import sys
import threading
from dataclasses import fields
from pathlib import Path
from typing import Any

from ease_cli.options import BusOptions, UsageError, load_config

PATH_KEYS = ("ca", "certificate", "private_key", "users_file")
BOOL_KEYS = ("gate", "handshake_limits")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--listen", action="append",
                        help="endpoint to listen on, tls/HOST:PORT or tcp/HOST:PORT (repeatable; "
                             "default: the config's [router] listen)")
    parser.add_argument("--duration", type=float,
                        help="stop after this many seconds (default: run until stopped)")


def router_config(table: dict[str, Any], base: Path, robot: str, listen: list[str] | None):  # type: ignore[no-untyped-def]
    """A RouterConfig from a [router] table, its paths taken relative to the config's folder."""
    from firmware_bridge.bus.router import RouterConfig

    known = {f.name for f in fields(RouterConfig)} - {"robot"}
    if unknown := set(table) - known:
        raise UsageError(f"unknown key(s) in [router]: {', '.join(sorted(unknown))}; known: "
                         f"{', '.join(sorted(known))}")
    values = dict(table)
    if wrong := [key for key in BOOL_KEYS if key in values and not isinstance(values[key], bool)]:
        raise UsageError(f"[router] {', '.join(wrong)} must be true or false")
    for key in PATH_KEYS:
        if values.get(key) is not None:
            values[key] = base / Path(values[key]).expanduser()
    if listen:
        values["listen"] = listen
    if "listen" in values:
        values["listen"] = tuple(values["listen"])
    return RouterConfig(robot=robot, **values)


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    from firmware_bridge.bus.router import Router

    table = load_config(args.config).get("router", {}) if args.config else {}
    base = args.config.resolve().parent if args.config else Path.cwd()
    config = router_config(table, base, bus.robot, args.listen)
    router = Router(config)
    checks = (("client certificates", config.tls),
              ("user names and passwords", config.users_file is not None))
    ways = " and ".join(way for way, used in checks if used)
    gated = "; tls/ connections pass the gate (a TLS ClientHello first)" if router.gates else ""
    print(f"ease router: ready, robot {config.robot}, listening on {', '.join(config.listen)}; identities "
          f"by {ways}; access control on, default deny{gated}", flush=True)
    stop = threading.Event()
    if args.duration is not None:
        timer = threading.Timer(args.duration, stop.set)
        timer.daemon = True  # a stop before the duration must not wait for it
        timer.start()
    try:
        router.run(stop)
    except KeyboardInterrupt:
        print("ease router: stopping", file=sys.stderr, flush=True)
    finally:
        router.close()
        for gate in router.gates:
            if gate.turned_away:
                reasons = ", ".join(f"{count} {reason}" for reason, count in sorted(gate.counts.items()))
                print(f"ease router: the gate of tls/{gate.address[0]}:{gate.address[1]} turned away "
                      f"{gate.turned_away} connection(s) before Zenoh saw them ({reasons})", file=sys.stderr,
                      flush=True)
    return 0
