"""Every check a config calls for, in bring-up order: the bus first, then each device."""

from __future__ import annotations

from collections.abc import Callable

from drivers.doctor import bus, devices
from drivers.doctor.findings import Finding, Verdict
from drivers.locobot.config import CanopenBaseConfig, DriveConfig, KobukiBaseConfig
from firmware_bridge.bus.options import BusOptions


def run_checks(config: DriveConfig, options: BusOptions,
               on_finding: Callable[[Finding], None] | None = None) -> list[Finding]:
    steps: list[tuple[str, Callable[[], list[Finding]]]] = [("bus", lambda: bus.bus(options))]
    if isinstance(config.base, KobukiBaseConfig):
        steps.append(("kobuki", lambda: devices.kobuki(config.base)))  # type: ignore[arg-type]
    elif isinstance(config.base, CanopenBaseConfig):
        steps.append(("can", lambda: devices.canopen(config.base)))  # type: ignore[arg-type]
    if config.arm is not None:
        steps.append(("dynamixel", lambda: devices.dynamixel(config.arm)))  # type: ignore[arg-type]
    if config.camera is not None:
        steps.append(("camera", lambda: devices.camera(config.camera)))  # type: ignore[arg-type]
    findings: list[Finding] = []
    for name, step in steps:
        try:
            found = step()
        except Exception as exc:  # a check that breaks is itself a finding, never a traceback
            found = [Finding(name, Verdict.FAIL, f"the check itself failed: {type(exc).__name__}: {exc}",
                             "report this with the config (it is a bug of the doctor)")]
        for finding in found:
            findings.append(finding)
            if on_finding is not None:
                on_finding(finding)
    return findings
