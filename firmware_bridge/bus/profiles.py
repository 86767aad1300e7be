"""Session profiles: how a process joins the bus.

`local` (the default) is peer-to-peer on loopback with multicast scouting off. Every process
first tries to listen on the profile's well-known *rendezvous* port; the one that gets it is
the rendezvous, the others listen on a free port and connect to it. Zenoh's gossip then tells
every peer about every other, so they form a mesh that survives the rendezvous leaving, and a
peer whose connect endpoint is not up yet keeps retrying. So no router is needed and no start
order matters. Tests give each run its own rendezvous port (`free_port()`), so parallel runs
never meet.

The `robot` profile (a router on the robot, TLS, access control) arrives with the security
issue; `profile_by_name` already names it so the command line can say so.
"""

from __future__ import annotations

import json
import os
import socket
from dataclasses import dataclass, field

import zenoh

DEFAULT_RENDEZVOUS_PORT = 7447
#: Lets a parent process (a test, `ease sim`) put its children on its own bus.
PORT_ENV = "EASE_ZENOH_PORT"
LOOPBACK = "127.0.0.1"


class ProfileError(RuntimeError):
    """A profile that does not exist or cannot be used here."""


@dataclass(frozen=True)
class SessionProfile:
    name: str = "local"
    rendezvous_port: int = DEFAULT_RENDEZVOUS_PORT
    host: str = LOOPBACK
    #: Link lease in ms: how soon a frozen peer is declared gone (Zenoh's default is 10 s).
    lease_ms: int | None = None
    #: Extra Zenoh settings, key path -> JSON5 value, applied last.
    overrides: dict[str, str] = field(default_factory=dict)

    @property
    def rendezvous_endpoint(self) -> str:
        return f"tcp/{self.host}:{self.rendezvous_port}"

    def zenoh_config(self, *, rendezvous: bool) -> zenoh.Config:
        """Config for the rendezvous peer (`rendezvous=True`) or for any other peer."""
        config = zenoh.Config()
        config.insert_json5("mode", '"peer"')
        # No traffic may leave loopback: no multicast scouting, explicit endpoints only.
        config.insert_json5("scouting/multicast/enabled", "false")
        listen = self.rendezvous_endpoint if rendezvous else f"tcp/{self.host}:0"
        config.insert_json5("listen/endpoints", json.dumps([listen]))
        config.insert_json5(
            "connect/endpoints", json.dumps([] if rendezvous else [self.rendezvous_endpoint])
        )
        if self.lease_ms is not None:
            config.insert_json5("transport/link/tx/lease", str(int(self.lease_ms)))
        for key, value in self.overrides.items():
            config.insert_json5(key, value)
        return config


def open_session(profile: SessionProfile) -> zenoh.Session:
    """Open a Zenoh session on the profile: rendezvous if the port is free, else a plain peer."""
    try:
        return zenoh.open(profile.zenoh_config(rendezvous=True))
    except zenoh.ZError as exc:
        if "Address already in use" not in str(exc):
            raise ProfileError(f"cannot open a Zenoh session on {profile.name!r}: {exc}") from exc
    try:
        return zenoh.open(profile.zenoh_config(rendezvous=False))
    except zenoh.ZError as exc:
        raise ProfileError(f"cannot open a Zenoh session on {profile.name!r}: {exc}") from exc


def free_port(host: str = LOOPBACK) -> int:
    """A TCP port that was free a moment ago, for a test's private rendezvous."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


PROFILES = ("local", "robot")


def profile_by_name(name: str, *, port: int | None = None, lease_ms: int | None = None) -> SessionProfile:
    """The named profile; the port falls back to $EASE_ZENOH_PORT, then the default."""
    if name == "local":
        if port is None:
            port = int(os.environ.get(PORT_ENV, DEFAULT_RENDEZVOUS_PORT))
        if not 0 < port < 65536:
            raise ProfileError(f"port {port} is not a TCP port")
        return SessionProfile(name="local", rendezvous_port=port, lease_ms=lease_ms)
    if name == "robot":
        raise ProfileError(
            "the 'robot' profile (router on the robot, TLS, access control) is not available yet: "
            "it arrives with the security issue; use --profile local"
        )
    raise ProfileError(f"unknown profile {name!r}; choose one of {', '.join(PROFILES)}")
