"""A serial port found and openable: the device path (and the symlink a udev rule makes), the
permission (the dialout group), a port some other process holds."""

from __future__ import annotations

import grp
import os
from pathlib import Path

from drivers.doctor.findings import Finding, failed, passed
from firmware_bridge.links.serial import (
    DeviceBusyError,
    DeviceMissingError,
    PermissionDeniedError,
    SerialConfig,
    SerialLink,
    SerialLinkError,
)


def _group_of(path: str) -> str:
    try:
        return grp.getgrgid(os.stat(path).st_gid).gr_name
    except (OSError, KeyError):
        return "dialout"


def open_port(check: str, config: SerialConfig) -> tuple[Finding, SerialLink | None]:
    """Open the port as the driver would; the finding, and the open link when it passed."""
    link = SerialLink(config)
    try:
        link.open()
    except DeviceMissingError as exc:
        return failed(check, f"{config.path} does not exist", config.udev_hint or str(exc)), None
    except PermissionDeniedError:
        group = _group_of(config.path)
        return failed(check, f"no permission to open {config.path} (owned by group {group!r})",
                      f"add yourself to the group (sudo usermod -aG {group} $USER, then log in "
                      "again), or install the udev rule of docs/hardware.md, which sets the mode"), None
    except DeviceBusyError:
        return failed(check, f"{config.path} is held by another process",
                      "stop `ease drive` (or whatever holds the port) before running the doctor"), None
    except SerialLinkError as exc:
        return failed(check, f"{config.path} cannot be opened: {exc}",
                      "check the device and the config"), None
    target = Path(config.path).resolve()
    via = f" (-> {target})" if str(target) != config.path else ""
    return passed(check, f"{config.path}{via} opened at {config.baud} baud"), link
