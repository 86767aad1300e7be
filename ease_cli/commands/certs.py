"""`ease certs`: everything a robot and its clients need for the robot profile, in one folder:
the robot's CA, the router's certificate (naming the robot's hosts), one client certificate per
identity (its common name is the identity), optionally passwords (the router's users file and
one password file per identity), and a config file for the router and for each identity. Prints
the config each one needs."""

from __future__ import annotations

import argparse
import secrets
from pathlib import Path

from ease_cli.options import BusOptions, UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, required=True, help="folder for the files (created)")
    parser.add_argument("--hosts", default="127.0.0.1,localhost",
                        help="the router's addresses and host names, comma-separated (the clients "
                             "connect to one of them; default 127.0.0.1,localhost)")
    parser.add_argument("--identities", default="agent,drivers,twin,operator,viewer",
                        help="client identities to issue, comma-separated (default: all)")
    parser.add_argument("--router-port", type=int, default=7448,
                        help="the router's TLS port (default 7448)")
    parser.add_argument("--passwords", action="store_true",
                        help="also ask a password of every client (users file and password files)")
    parser.add_argument("--force", action="store_true", help="replace a CA already in --out")


def _router_toml(robot: str, endpoint: str, passwords: bool) -> str:
    # The robot's name sets the keys the access control covers: the router must share it.
    lines = ["[bus]", f'robot = "{robot}"', "", "[router]", f'listen = ["{endpoint}"]', 'ca = "ca.pem"',
             'certificate = "router.pem"', 'private_key = "router.key"']
    if passwords:
        lines.append('users_file = "users.txt"')
    return "\n".join(lines) + "\n"


def _client_toml(robot: str, endpoint: str, identity: str, passwords: bool) -> str:
    lines = ["[bus]", 'profile = "robot"', f'robot = "{robot}"', f'router = "{endpoint}"',
             f'identity = "{identity}"', 'ca = "ca.pem"', f'certificate = "{identity}.pem"',
             f'private_key = "{identity}.key"']
    if passwords:
        lines.append(f'password_file = "{identity}.password"')
    return "\n".join(lines) + "\n"


def _write_secret(path: Path, text: str) -> None:
    path.touch(mode=0o600)
    path.chmod(0o600)
    path.write_text(text)


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    from firmware_bridge.bus import certificates
    from firmware_bridge.bus.profiles import check_router_endpoint
    from firmware_bridge.bus.security import parse_identity

    hosts = tuple(h.strip() for h in args.hosts.split(",") if h.strip())
    if not hosts:
        raise UsageError("--hosts needs at least one address or host name of the router")
    try:
        identities = [parse_identity(i.strip()) for i in args.identities.split(",") if i.strip()]
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    endpoint = f"tls/{hosts[0]}:{args.router_port}"
    check_router_endpoint(endpoint)
    out: Path = args.out
    if (out / "ca.pem").exists() and not args.force:
        raise UsageError(f"{out} already holds a CA; --force replaces it (and every certificate it signed "
                         "stops working)")
    out.mkdir(parents=True, exist_ok=True)
    authority = certificates.create_authority(out, bus.robot)
    certificates.issue(authority, out, certificates.ROUTER_NAME, hosts=hosts, server=True)
    for identity in identities:
        certificates.issue(authority, out, identity.value)
    if args.passwords:
        passwords = {identity.value: secrets.token_urlsafe(18) for identity in identities}
        _write_secret(out / "users.txt", "".join(f"{i}:{p}\n" for i, p in passwords.items()))
        for identity, password in passwords.items():
            _write_secret(out / f"{identity}.password", password + "\n")
    (out / "router.toml").write_text(_router_toml(bus.robot, endpoint, args.passwords))
    print(f"ease certs: wrote the CA, the router's certificate (for {', '.join(hosts)}) and "
          f"{len(identities)} client certificate(s) to {out}\n")
    print(f"# on the robot: ease router --config {out / 'router.toml'}\n# {out / 'router.toml'}")
    print(_router_toml(bus.robot, endpoint, args.passwords))
    for identity in identities:
        path = out / f"{identity.value}.toml"
        path.write_text(_client_toml(bus.robot, endpoint, identity.value, args.passwords))
        print(f"# {identity.value}: ease ... --config {path}   (copy ca.pem, {identity.value}.pem, "
              f"{identity.value}.key{', ' + identity.value + '.password' if args.passwords else ''})")
        print(path.read_text())
    print("# Keep ca.key off the robot and the workstation: it signs new identities.")
    return 0
