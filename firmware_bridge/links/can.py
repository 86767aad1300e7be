"""CAN buses through python-can, from config: `socketcan` on a robot, `virtual` in tests.

The serial-port-based python-can interfaces would pull in pyserial, and multicast CAN
(udp_multicast) would leave loopback; both are refused by name.
"""

from __future__ import annotations

from dataclasses import dataclass

import can
import canopen

ALLOWED_INTERFACES = ("socketcan", "virtual")
_REFUSED = {
    "serial": "needs pyserial", "slcan": "needs pyserial (bring the adapter up with slcand "
    "as a socketcan device instead)", "seeedstudio": "needs pyserial", "robotell": "needs pyserial",
    "udp_multicast": "sends multicast traffic off this machine",
}


class CanLinkError(RuntimeError):
    pass


@dataclass(frozen=True)
class CanConfig:
    interface: str = "socketcan"
    channel: str = "can0"
    bitrate: int = 1_000_000

    def check(self) -> None:
        if self.interface in _REFUSED:
            raise CanLinkError(f"CAN interface {self.interface!r} is not used here: it "
                               f"{_REFUSED[self.interface]}; use one of {ALLOWED_INTERFACES}")
        if self.interface not in ALLOWED_INTERFACES:
            raise CanLinkError(f"unknown CAN interface {self.interface!r}; use one of {ALLOWED_INTERFACES}")


def _kwargs(config: CanConfig) -> dict[str, object]:
    kwargs: dict[str, object] = {"interface": config.interface, "channel": config.channel}
    if config.interface == "socketcan":
        kwargs["bitrate"] = config.bitrate
    return kwargs


def open_bus(config: CanConfig) -> can.BusABC:
    config.check()
    try:
        return can.Bus(**_kwargs(config))  # type: ignore[arg-type]
    except (OSError, can.CanError) as exc:
        raise CanLinkError(
            f"cannot open CAN {config.interface} channel {config.channel}: {exc}; on a robot, "
            f"bring it up first: sudo ip link set {config.channel} up type can bitrate {config.bitrate}"
        ) from None


def open_network(config: CanConfig) -> canopen.Network:
    """A CANopen network on the configured bus (its reader thread runs until disconnect)."""
    network = canopen.Network()
    network.bus = open_bus(config)
    return network.connect()  # starts the notifier on the bus we opened
