"""Session profiles: how a process joins the bus.

`local` (the default) is peer-to-peer on loopback with multicast scouting off. Every process
first tries to listen on the profile's well-known *rendezvous* port; the one that gets it is
the rendezvous, the others listen on a free port and connect to it. Zenoh's gossip then tells
every peer about every other, so they form a mesh that survives the rendezvous leaving, and a
peer whose connect endpoint is not up yet keeps retrying. So no router is needed and no start
order matters. Tests give each run its own rendezvous port (`free_port()`), so parallel runs
never meet.

`robot` is for a deployed robot: every process is a Zenoh *client* of the robot's router
(`ease router`), reachable over TLS with client certificates and/or a user name and password,
whose access control (`security.py`) says what each identity may publish. A node on this profile
checks its own publications against the same table, and a session the router refuses is
explained (no router there, a certificate the robot's CA did not sign, a wrong password) rather
than left to Zenoh's message. See docs/deployment.md.
"""

from __future__ import annotations

import json
import os
import socket
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from firmware_bridge.bus.qos import queue_settings

DEFAULT_RENDEZVOUS_PORT = 7447
#: Lets a parent process (a test, `ease sim`) put its children on its own bus.
PORT_ENV = "EASE_ZENOH_PORT"
LOOPBACK = "127.0.0.1"


class ProfileError(RuntimeError):
    """A profile that does not exist or cannot be used here."""


@dataclass(frozen=True)
class Credentials:
    """How a node proves who it is to the robot's router: its identity (the certificate's common
    name and/or the user name) and the files that back it."""

    identity: str
    ca: Path | None = None  # the robot's CA: the router's certificate must be signed by it
    certificate: Path | None = None  # this identity's client certificate (mutual TLS)
    private_key: Path | None = None
    password_file: Path | None = None  # one line, the password; never on a command line

    def password(self) -> str:
        if self.password_file is None:
            raise ProfileError("no password file for the robot profile")
        try:
            text = self.password_file.read_text().strip()
        except OSError as exc:
            raise ProfileError(f"cannot read the password file {self.password_file}: "
                               f"{exc.strerror}") from None
        if not text:
            raise ProfileError(f"the password file {self.password_file} is empty")
        return text


@dataclass(frozen=True)
class SessionProfile:
    name: str = "local"
    rendezvous_port: int = DEFAULT_RENDEZVOUS_PORT
    host: str = LOOPBACK
    #: Link lease in ms: how soon a frozen peer is declared gone (Zenoh's default is 10 s).
    lease_ms: int | None = None
    #: Extra Zenoh settings, key path -> JSON5 value, applied last.
    overrides: dict[str, str] = field(default_factory=dict)
    #: The robot profile: the router's endpoint (`tls/HOST:PORT` or `tcp/HOST:PORT`) and who we are.
    router: str | None = None
    credentials: Credentials | None = None

    @property
    def rendezvous_endpoint(self) -> str:
        return f"tcp/{self.host}:{self.rendezvous_port}"

    @property
    def identity(self) -> str | None:
        """The identity the router knows this node by (robot profile), None on the local one."""
        return self.credentials.identity if self.credentials is not None else None

    def zenoh_config(self, *, rendezvous: bool) -> zenoh.Config:
        """Config for the rendezvous peer (`rendezvous=True`) or for any other peer; on the robot
        profile, for a client of the robot's router."""
        if self.router is not None:
            return self._client_config()
        config = zenoh.Config()
        config.insert_json5("mode", '"peer"')
        # No traffic may leave loopback: no multicast scouting, explicit endpoints only.
        config.insert_json5("scouting/multicast/enabled", "false")
        listen = self.rendezvous_endpoint if rendezvous else f"tcp/{self.host}:0"
        config.insert_json5("listen/endpoints", json.dumps([listen]))
        config.insert_json5(
            "connect/endpoints", json.dumps([] if rendezvous else [self.rendezvous_endpoint])
        )
        apply_shared_settings(config, self.lease_ms, self.overrides)
        return config

    def _client_config(self) -> zenoh.Config:
        assert self.router is not None and self.credentials is not None
        config = zenoh.Config()
        config.insert_json5("mode", '"client"')
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("connect/endpoints", json.dumps([self.router]))
        config.insert_json5("listen/endpoints", "[]")
        credentials = self.credentials
        if credentials.ca is not None:
            config.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(credentials.ca)))
        if credentials.certificate is not None and credentials.private_key is not None:
            config.insert_json5("transport/link/tls/enable_mtls", "true")
            for key, path in (("connect_certificate", credentials.certificate),
                              ("connect_private_key", credentials.private_key)):
                config.insert_json5(f"transport/link/tls/{key}", json.dumps(str(path)))
        if credentials.password_file is not None:
            config.insert_json5("transport/auth/usrpwd/user", json.dumps(credentials.identity))
            config.insert_json5("transport/auth/usrpwd/password", json.dumps(credentials.password()))
        apply_shared_settings(config, self.lease_ms, self.overrides)
        return config


def apply_shared_settings(config: zenoh.Config, lease_ms: int | None, overrides: dict[str, str]) -> None:
    """What every session of ours sets, peer, client or router: the command priorities' queue
    sizes, the link lease (how soon a frozen peer is declared gone), then any overrides."""
    for key, value in queue_settings().items():
        config.insert_json5(key, value)
    if lease_ms is not None:
        config.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    for key, value in overrides.items():
        config.insert_json5(key, value)


def open_session(profile: SessionProfile) -> zenoh.Session:
    """Open a Zenoh session on the profile: rendezvous if the port is free, else a plain peer;
    on the robot profile, a client of the robot's router."""
    if profile.router is not None:
        from firmware_bridge.bus.robot_session import open_robot_session

        return open_robot_session(profile)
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


def profile_by_name(name: str, *, port: int | None = None, lease_ms: int | None = None,
                    router: str | None = None, credentials: Credentials | None = None) -> SessionProfile:
    """The named profile; the port falls back to $EASE_ZENOH_PORT, then the default. The robot
    profile needs the router's endpoint and this node's credentials (a config's [bus] table)."""
    if name == "local":
        if port is None:
            port = int(os.environ.get(PORT_ENV, DEFAULT_RENDEZVOUS_PORT))
        if not 0 < port < 65536:
            raise ProfileError(f"port {port} is not a TCP port")
        return SessionProfile(name="local", rendezvous_port=port, lease_ms=lease_ms)
    if name == "robot":
        if router is None or credentials is None:
            raise ProfileError(
                "the 'robot' profile needs the robot's router and this node's identity: give a config "
                "file (--config) whose [bus] table sets router, identity and its certificate and/or "
                "password file (`ease certs` writes them; see docs/deployment.md)")
        check_router_endpoint(router)
        return SessionProfile(name="robot", lease_ms=lease_ms, router=router, credentials=credentials)
    raise ProfileError(f"unknown profile {name!r}; choose one of {', '.join(PROFILES)}")


def check_router_endpoint(endpoint: str) -> tuple[str, str, int]:
    """(protocol, host, port) of a `tls/HOST:PORT` or `tcp/HOST:PORT` endpoint, or a clear error."""
    protocol, _, address = endpoint.partition("/")
    host, _, port = address.rpartition(":")
    if protocol not in ("tls", "tcp") or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ProfileError(f"router endpoint {endpoint!r} is not tls/HOST:PORT or tcp/HOST:PORT")
    return protocol, host.strip("[]"), int(port)
