"""Options every `ease` subcommand shares, from the command line over a TOML config file."""

from __future__ import annotations

import argparse
import logging
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from firmware_bridge.bus.profiles import PROFILES, Credentials, SessionProfile, profile_by_name
from firmware_bridge.bus.topics import DEFAULT_ROBOT, Topic, validate_robot_name


def parse_topics(text: str) -> tuple[Topic, ...]:
    """Comma-separated registry topic names (`camera/color,agent/events`)."""
    names = [part.strip().strip("/") for part in text.split(",") if part.strip()]
    unknown = [n for n in names if n not in Topic._value2member_map_]
    if unknown or not names:
        known = ", ".join(t.value for t in Topic)
        raise argparse.ArgumentTypeError(f"unknown topics {unknown}; known: {known}")
    return tuple(Topic(n) for n in names)


def check_scenario(name: str) -> None:
    """A clear error for a scenario the twin does not know."""
    from sim_twin import scenarios

    if name not in scenarios.SCENARIOS:
        raise UsageError(f"unknown scenario {name!r}; known: {', '.join(sorted(scenarios.SCENARIOS))}")


def parse_actions(text: str) -> tuple[str, ...]:
    """An argparse type: a comma-separated list of the people's atomic actions."""
    from sim_twin.people import ACTIONS

    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if not names or any(name not in ACTIONS for name in names):
        raise argparse.ArgumentTypeError(f"actions are a comma-separated list of {', '.join(ACTIONS)}")
    return names


class UsageError(Exception):
    """A mistake the user can fix; printed without a traceback, exit status 2."""


@dataclass(frozen=True)
class BusOptions:
    robot: str = DEFAULT_ROBOT
    profile: str = "local"
    #: Rendezvous port of the local profile (None: $EASE_ZENOH_PORT, then 7447).
    port: int | None = None
    lease_ms: int | None = None
    # The robot profile (from a config's [bus] table; paths relative to the config file):
    router: str | None = None  # the robot's router, tls/HOST:PORT or tcp/HOST:PORT
    identity: str | None = None  # agent, drivers, twin, operator or viewer
    ca: str | None = None
    certificate: str | None = None
    private_key: str | None = None
    password_file: str | None = None
    #: The folder relative paths are taken from (the config file's); not a [bus] key.
    base: str = "."

    def credentials(self) -> Credentials | None:
        if self.identity is None:
            return None

        def path(value: str | None) -> Path | None:
            return None if value is None else Path(self.base) / Path(value).expanduser()

        return Credentials(self.identity, path(self.ca), path(self.certificate), path(self.private_key),
                           path(self.password_file))

    def session_profile(self) -> SessionProfile:
        return profile_by_name(self.profile, port=self.port, lease_ms=self.lease_ms, router=self.router,
                               credentials=self.credentials())


def add_common_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("common options")
    # Defaults are None so that a value from --config is only overridden when given here.
    group.add_argument("--robot", help=f"robot name, the first chunk of every key (default {DEFAULT_ROBOT})")
    group.add_argument("--profile", choices=PROFILES, help="session profile (default local)")
    group.add_argument("--port", type=int, help="rendezvous port of the local profile (default 7447)")
    group.add_argument("--config", type=Path, help="TOML config file; its [bus] table sets the above")
    group.add_argument("--log-level", default=None,
                       choices=["debug", "info", "warning", "error"], help="default warning")


def load_config(path: Path | None) -> dict[str, Any]:
    if path is None:
        return {}
    try:
        with path.open("rb") as file:
            return tomllib.load(file)
    except FileNotFoundError:
        raise UsageError(f"config file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"config file {path} is not valid TOML: {exc}") from None


def bus_options(args: argparse.Namespace, config: dict[str, Any]) -> BusOptions:
    table = config.get("bus", {})
    known = {f.name for f in fields(BusOptions)} - {"base"}
    unknown = set(table) - known
    if unknown:
        raise UsageError(f"unknown key(s) in [bus]: {', '.join(sorted(unknown))}; "
                         f"known: {', '.join(sorted(known))}")
    values = {**table, **{k: getattr(args, k) for k in known if getattr(args, k, None) is not None}}
    if getattr(args, "config", None) is not None:
        values["base"] = str(Path(args.config).resolve().parent)
    options = BusOptions(**values)
    try:
        validate_robot_name(options.robot)
        if options.identity is not None:
            from firmware_bridge.bus.security import parse_identity

            parse_identity(options.identity)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return options


def configure_logging(args: argparse.Namespace, config: dict[str, Any]) -> None:
    level = args.log_level or config.get("log_level", "warning")
    logging.basicConfig(level=level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
