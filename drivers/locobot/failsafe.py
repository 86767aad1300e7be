"""What the supervisor does at a device when its driver has died: the stop the driver can no
longer send.

The Kobuki's firmware keeps its last Base Control command (assume it does not stop by itself,
`shared/reference/hardware.md`), so a driver killed mid-motion leaves the base driving until
someone tells it otherwise; the driver's own watchdog died with it. `ease drive` notices the exit
within milliseconds and calls `stop_base`: the dead driver's port is free again (the kernel
closed its descriptor), so the supervisor opens it, sends zero Base Control a few times and
lets go, and only then restarts the driver.
"""

from __future__ import annotations

import time

from drivers.locobot.config import KOBUKI_UDEV_HINT, CanopenBaseConfig, KobukiBaseConfig
from firmware_bridge.links.serial import SerialConfig, SerialLink, SerialLinkError
from firmware_bridge.protocols import kobuki as k

#: Zero commands sent, 20 ms apart, in case one is lost on the line.
STOP_REPEATS = 3


def send_kobuki_stop(link: SerialLink) -> None:
    """Zero Base Control, STOP_REPEATS times (raises SerialLinkError if the link fails)."""
    stop = k.encode(k.BaseControl(0, 0))
    for index in range(STOP_REPEATS):
        link.write(stop)
        if index < STOP_REPEATS - 1:
            time.sleep(0.02)


def stop_base(config: KobukiBaseConfig | CanopenBaseConfig) -> str:
    """Stop the base at its device; what was done, for the supervisor's message."""
    if isinstance(config, CanopenBaseConfig):
        # Not done yet: the CiA 402 quick stop from outside the driver. The drives' own
        # heartbeat-consumer or PDO timeout is what stops them today.
        return "no stop sent (CANopen base: the drives' own timeout stops them)"
    try:
        with SerialLink(SerialConfig(config.port, config.baud, udev_hint=KOBUKI_UDEV_HINT)) as link:
            send_kobuki_stop(link)
    except SerialLinkError as exc:
        return f"could not send the stop ({exc})"
    return f"zero Base Control sent on {config.port}"
