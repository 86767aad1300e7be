"""The one reader of a TOML config file, for `ease` and for every process it starts (drivers,
emulators): the file's tables, remembering the file so that a problem found later names it."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any


class ConfigError(ValueError):
    """A config file that cannot be used, with what to change."""


class ConfigFile(dict[str, Any]):
    """A config file's tables and its path (a driver process reads the tables once, for both
    its own config and the [bus] table)."""

    def __init__(self, tables: dict[str, Any], path: Path | None) -> None:
        super().__init__(tables)
        self.path = path


def read_config(path: Path | None) -> ConfigFile:
    """The TOML file's tables (none for no file), or a ConfigError naming the file."""
    if path is None:
        return ConfigFile({}, None)
    try:
        with path.open("rb") as file:
            return ConfigFile(tomllib.load(file), path)
    except FileNotFoundError:
        raise ConfigError(f"config file {path} does not exist") from None
    except OSError as exc:  # a folder, no permission: one line, not a traceback
        raise ConfigError(f"cannot read config file {path}: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {path} is not valid TOML: {exc}") from None
