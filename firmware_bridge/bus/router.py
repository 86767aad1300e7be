"""The robot's router: a Zenoh session in router mode (`zenohd` is not on PyPI; a Python router
is a full one, with TLS, user/password and access control), the only door to the robot's bus.

It listens on the configured endpoints (TLS with client certificates, and/or TCP with a user
name and password), and applies the access-control table of `security.access_control`, default
deny. Multicast scouting is off; nothing is listened on that the config does not name.
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from firmware_bridge.bus import certificates, security
from firmware_bridge.bus.profiles import ProfileError, apply_shared_settings, check_router_endpoint
from firmware_bridge.bus.topics import DEFAULT_ROBOT, validate_robot_name


@dataclass(frozen=True)
class RouterConfig:
    robot: str = DEFAULT_ROBOT
    listen: tuple[str, ...] = ("tls/127.0.0.1:7448",)
    ca: Path | None = None  # clients' certificates must be signed by it (mutual TLS)
    certificate: Path | None = None  # the router's own
    private_key: Path | None = None
    users_file: Path | None = None  # "identity:password" lines; None: no passwords asked
    #: Link lease in ms: how soon a frozen client is declared gone (Zenoh's default is 10 s).
    lease_ms: int | None = None
    overrides: dict[str, str] = field(default_factory=dict)

    @property
    def tls(self) -> bool:
        return any(endpoint.startswith("tls/") for endpoint in self.listen)

    def check(self) -> None:
        """Raise ProfileError saying what is missing or wrong before Zenoh is asked."""
        validate_robot_name(self.robot)
        if not self.listen:
            raise ProfileError("the router listens nowhere: give listen endpoints")
        for endpoint in self.listen:
            check_router_endpoint(endpoint)
        if self.tls and None in (self.ca, self.certificate, self.private_key):
            raise ProfileError("a tls/ endpoint needs ca, certificate and private_key "
                               "(`ease certs` makes them)")
        if self.tls and self.users_file is not None and any(e.startswith("tcp/") for e in self.listen):
            raise ProfileError("with client certificates and passwords both, the router matches each client "
                               "by both, and a tcp/ endpoint carries no certificate: its clients could do "
                               "nothing. Listen on tls/ only, or use passwords alone")
        if not self.tls and self.users_file is None:
            raise ProfileError("the router would not know who connects: listen on tls/ with client "
                               "certificates, or give a users_file, or both")
        for label, path in (("ca", self.ca), ("certificate", self.certificate),
                            ("private_key", self.private_key), ("users_file", self.users_file)):
            if path is not None and not path.is_file():
                raise ProfileError(f"the router's {label} {path} does not exist")
        if self.tls:
            assert self.certificate is not None and self.ca is not None
            if found := certificates.problems(self.certificate, self.private_key, self.ca):
                raise ProfileError("the router's certificate cannot work: " + "; ".join(found))
        if self.users_file is not None:
            lines = [line for line in self.users_file.read_text().splitlines() if line.strip()]
            bad = [n for n, line in enumerate(lines, 1) if ":" not in line or not line.split(":", 1)[1]]
            if not lines or bad:
                raise ProfileError(f"the users file {self.users_file} must hold identity:password lines "
                                   f"(line(s) {bad or 'none at all'})")
            unknown = sorted({line.split(":", 1)[0] for line in lines} - set(security.Identity))
            if unknown:
                raise ProfileError(f"the users file names unknown identities {unknown}; known: "
                                   f"{', '.join(security.Identity)}")

    def zenoh_config(self) -> zenoh.Config:
        config = zenoh.Config()
        config.insert_json5("mode", '"router"')
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        config.insert_json5("connect/endpoints", "[]")
        if self.tls:
            config.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(self.ca)))
            config.insert_json5("transport/link/tls/listen_certificate", json.dumps(str(self.certificate)))
            config.insert_json5("transport/link/tls/listen_private_key", json.dumps(str(self.private_key)))
            config.insert_json5("transport/link/tls/enable_mtls", "true")
        if self.users_file is not None:
            config.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(self.users_file)))
        table = security.access_control(self.robot, by_username=self.users_file is not None,
                                        by_certificate=self.tls)
        config.insert_json5("access_control", json.dumps(table))
        apply_shared_settings(config, self.lease_ms, self.overrides)
        return config


class Router:
    """The router session; `run` blocks until `stop` is set."""

    def __init__(self, config: RouterConfig) -> None:
        config.check()
        self.config = config
        try:
            self.session = zenoh.open(config.zenoh_config())
        except zenoh.ZError as exc:
            raise ProfileError(f"the router cannot start on {', '.join(config.listen)}: {exc}") from None

    def run(self, stop: threading.Event) -> None:
        stop.wait()

    def close(self) -> None:
        try:
            self.session.close()
        except zenoh.ZError:  # clients that froze can make the close time out; we leave anyway
            pass
