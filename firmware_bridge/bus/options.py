"""The bus options of every process: one parser, one loader, one way to hand them on.

A process reads them from its config file's [bus] table, overridden by the command line (the
options are derived from `BusOptions`' fields, not restated). A process that starts others
(`ease drive`, `ease sim`) passes them on with `bus_arguments`, so a child joins
exactly the bus its parent did: the same robot, profile, router and credentials. Paths are made
absolute on load (a config's relative to its file, the command line's to the working folder),
so they mean the same in a child started elsewhere.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from firmware_bridge.bus.profiles import PROFILES, Credentials, SessionProfile, profile_by_name
from firmware_bridge.bus.topics import DEFAULT_ROBOT, validate_robot_name


class BusOptionsError(ValueError):
    """Bus options that cannot be used, with what to change."""


@dataclass(frozen=True)
class BusOptions:
    robot: str = DEFAULT_ROBOT
    profile: str = "local"
    #: Rendezvous port of the local profile (None: $EASE_ZENOH_PORT, then 7447).
    port: int | None = None
    #: Link lease in ms: how soon a frozen peer is declared gone (Zenoh's default is 10 s).
    lease_ms: int | None = None
    # The robot profile (docs/deployment.md):
    router: str | None = None  # the robot's router, tls/HOST:PORT or tcp/HOST:PORT
    identity: str | None = None  # agent, drivers, twin, operator or viewer
    ca: str | None = None
    certificate: str | None = None
    private_key: str | None = None
    password_file: str | None = None

    def credentials(self) -> Credentials | None:
        if self.identity is None:
            return None

        def path(value: str | None) -> Path | None:
            return None if value is None else Path(value)

        return Credentials(self.identity, path(self.ca), path(self.certificate), path(self.private_key),
                           path(self.password_file))

    def session_profile(self) -> SessionProfile:
        return profile_by_name(self.profile, port=self.port, lease_ms=self.lease_ms, router=self.router,
                               credentials=self.credentials())


PATH_FIELDS = ("ca", "certificate", "private_key", "password_file")
_HELP = {
    "robot": f"robot name, the first chunk of every key (default {DEFAULT_ROBOT})",
    "profile": "session profile (default local)",
    "port": "rendezvous port of the local profile (default 7447)",
    "lease_ms": "link lease in ms: how soon a frozen peer is declared gone",
    "router": "robot profile: the router, tls/HOST:PORT",
    "identity": "robot profile: who this node is (agent, drivers, twin, operator, viewer)",
    "ca": "robot profile: the robot's CA certificate",
    "certificate": "robot profile: this identity's client certificate",
    "private_key": "robot profile: the certificate's private key",
    "password_file": "robot profile: a file holding this identity's password",
}
_TYPES: dict[str, Any] = {"port": int, "lease_ms": int}


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def add_bus_options(parser: argparse.ArgumentParser) -> None:
    """The bus options, one per `BusOptions` field. Defaults are None so that a value from a
    config file is only overridden when given on the command line."""
    group = parser.add_argument_group("bus options (a config's [bus] table sets these too)")
    for f in fields(BusOptions):
        kwargs: dict[str, Any] = {"dest": f.name, "help": _HELP[f.name], "type": _TYPES.get(f.name, str)}
        if f.name == "profile":
            kwargs["choices"] = PROFILES
        group.add_argument(_flag(f.name), **kwargs)


def bus_options(args: argparse.Namespace, config: dict[str, Any], config_path: Path | None) -> BusOptions:
    """The options from the config's [bus] table, overridden by those given in `args`."""
    table = config.get("bus", {})
    if not isinstance(table, dict):
        raise BusOptionsError(f"[bus] in {config_path} must be a table")
    known = {f.name for f in fields(BusOptions)}
    unknown = set(table) - known
    if unknown:
        raise BusOptionsError(f"unknown key(s) in [bus]: {', '.join(sorted(unknown))}; "
                              f"known: {', '.join(sorted(known))}")
    config_folder = Path(config_path).resolve().parent if config_path is not None else Path.cwd()
    values: dict[str, Any] = {}
    for name, value in table.items():
        values[name] = _absolute(value, config_folder) if name in PATH_FIELDS else value
    for name in known:
        given = getattr(args, name, None)
        if given is not None:
            values[name] = str(Path(given).expanduser().resolve()) if name in PATH_FIELDS else given
    for name in ("port", "lease_ms"):
        if name in values and (not isinstance(values[name], int) or isinstance(values[name], bool)
                               or values[name] <= 0):
            raise BusOptionsError(f"[bus] {name} must be a positive whole number, not {values[name]!r}")
    options = BusOptions(**values)
    try:
        validate_robot_name(options.robot)
        if options.identity is not None:
            from firmware_bridge.bus.security import parse_identity

            parse_identity(options.identity)
    except ValueError as exc:
        raise BusOptionsError(str(exc)) from None
    return options


def _absolute(value: Any, folder: Path) -> str:
    if not isinstance(value, str):
        raise BusOptionsError(f"[bus] paths are strings, not {value!r}")
    return str((folder / Path(value).expanduser()).resolve())


def bus_arguments(bus: BusOptions) -> list[str]:
    """Command-line options that make a child process join the same bus as `bus` describes:
    every option that is set, paths absolute."""
    arguments: list[str] = []
    for f in fields(BusOptions):
        value = getattr(bus, f.name)
        if value is not None:
            arguments += [_flag(f.name), str(value)]
    return arguments
