"""`python -m ease_cli.emulated_can base --config FILE ...`: the CANopen base driver with its
emulated CiA 402 wheel drives in the same process.

python-can's virtual channel reaches only within one process, so for an [emulator]-enabled
config whose CANopen base is on the `virtual` interface, the drives must live beside the driver.
This composition sits in the command line, the one layer that may import both the drivers and
the emulators (which sit side by side and never import each other). The arguments are the driver
runner's (`drivers.locobot.run`).
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

from drivers.locobot import run
from drivers.locobot.config import CanopenBaseConfig, DriveConfig
from emulators.virtual_cia402 import VirtualDriveBus


def needs_emulated_drives(config: DriveConfig) -> bool:
    base = config.base
    return (config.emulator.enabled and isinstance(base, CanopenBaseConfig)
            and base.interface == "virtual")


@contextlib.contextmanager
def emulated_drives(config: DriveConfig) -> Iterator[None]:
    """The config's emulated CiA 402 drives in this process while the block runs (nothing for a
    config that needs none)."""
    base = config.base
    if not (isinstance(base, CanopenBaseConfig) and needs_emulated_drives(config)):
        yield
        return
    with VirtualDriveBus(base.channel, (base.left_node, base.right_node)):
        yield


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parsed = run.parse_arguments(argv)
    try:
        config, _ = run.load(parsed)
    except run.UnusableConfig as exc:
        print(f"{parsed.driver}: {exc}", file=sys.stderr)
        return run.EXIT_CONFIG
    if parsed.driver != "base":
        return run.main(argv)
    with emulated_drives(config):
        return run.main(argv)


if __name__ == "__main__":
    sys.exit(main())
