"""Options every `ease` subcommand shares, from the command line over a TOML config file."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from firmware_bridge.bus import options as bus
from firmware_bridge.bus.options import BusOptions, BusOptionsError, add_bus_options
from firmware_bridge.bus.topics import Topic
from firmware_bridge.config_file import ConfigError, read_config

if TYPE_CHECKING:
    from sim_twin.scenarios import Scenario

__all__ = ["BusOptions", "UsageError", "add_common_options", "bus_options", "load_config"]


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


def scenario_of(name: str, file: Path | None) -> str | Scenario:
    """What `--scenario NAME` or `--scenario-file F` names (the file wins), or a UsageError that
    names the bad key and the file."""
    if file is None:
        check_scenario(name)
        return name
    return scenario_file(file)


def scenario_file(file: Path) -> Scenario:
    """The scenario a TOML file describes, or a UsageError naming the bad key and the file."""
    from sim_twin import scenarios

    try:
        return scenarios.load_scenario(file)
    except scenarios.ScenarioFileError as exc:
        raise UsageError(str(exc)) from None


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
    from sim_twin import scenarios

    parser.add_argument("--scenario", default="room", help=f"one of {', '.join(sorted(scenarios.SCENARIOS))}")
    parser.add_argument("--scenario-file", type=Path, metavar="F",
                        help="a scenario of your own, as TOML (like sim_twin/scenario_files/*.toml)")


#: `--steer` (ease agent, ease sim): who turns the base, as `ControllerConfig.steer` names it.
STEERING = {"policy": "the learned policy", "focus": "a PID on its focus point"}
#: The command line's default: the focus PID keeps the person in view where the learned policy
#: does not yet (docs/control.md "Steering by the focus point"); neither reads a label at run time.
DEFAULT_STEERING = "focus"


def add_steer_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steer", choices=tuple(STEERING), default=DEFAULT_STEERING,
                        help="who drives the base: a PID on the agent's focus point u_t, its bearing and "
                             "the distance its row says (default), or the learned policy (docs/control.md)")
    parser.add_argument("--head", action="store_true",
                        help="move the camera head too: held steady while the base turns, a jump to face "
                             "the tracked focus near the edge of the view (with --steer focus; "
                             "docs/control.md, 'The camera head')")


def check_head_option(args: argparse.Namespace) -> None:
    """--head moves the head for the focus steering, whose base follows where the head looks."""
    if args.head and args.steer != "focus":
        raise UsageError("--head needs --steer focus: the base follows where the head looks")


def parse_actions(text: str) -> tuple[str, ...]:
    """An argparse type: a comma-separated list of the people's atomic actions."""
    from sim_twin.people import ACTIONS

    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if not names or any(name not in ACTIONS for name in names):
        raise argparse.ArgumentTypeError(f"actions are a comma-separated list of {', '.join(ACTIONS)}")
    return names


@dataclass(frozen=True)
class ConfigOption:
    """A command-line option that sets one field of a config dataclass. Its default is the
    dataclass's, never restated here: the option stays None unless given (`given_fields`)."""

    flag: str
    field: str
    type: Callable[[str], Any]
    help: str
    config: str  # the dataclass's name, for the help text ("default: TrainConfig.steps")

    def add_to(self, parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
        parser.add_argument(self.flag, dest=self.field, type=self.type, default=None,
                            metavar=self.flag.lstrip("-").upper().replace("-", "_"),
                            help=f"{self.help} (default: {self.config}.{self.field})")


def given_fields(args: argparse.Namespace, options: tuple[ConfigOption, ...]) -> dict[str, Any]:
    """The fields the user set on the command line; the dataclass keeps its defaults for the rest."""
    return {o.field: getattr(args, o.field) for o in options if getattr(args, o.field) is not None}


class UsageError(Exception):
    """A mistake the user can fix; printed without a traceback, exit status 2."""


def add_common_options(parser: argparse.ArgumentParser) -> None:
    add_bus_options(parser)
    group = parser.add_argument_group("common options")
    group.add_argument("--config", type=Path, help="TOML config file; its [bus] table sets the bus options")
    group.add_argument("--log-level", default=None,
                       choices=["debug", "info", "warning", "error"], help="default warning")


def load_config(path: Path | None) -> dict[str, Any]:
    """The config file's tables, read as every process `ease` starts reads it."""
    try:
        return read_config(path)
    except ConfigError as exc:
        raise UsageError(str(exc)) from None


def bus_options(args: argparse.Namespace, config: dict[str, Any]) -> BusOptions:
    try:
        return bus.bus_options(args, config, getattr(args, "config", None))
    except BusOptionsError as exc:
        raise UsageError(str(exc)) from None


def configure_logging(args: argparse.Namespace, config: dict[str, Any]) -> None:
    level = args.log_level or config.get("log_level", "warning")
    logging.basicConfig(level=level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
