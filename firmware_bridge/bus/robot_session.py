"""Opening a client session on the robot profile, and saying why the router refused one.

Zenoh's own error for a refused session is "Unable to connect to any of [...]" whether nothing
listens there, the TLS handshake failed or the password was wrong. The causes are told apart
here: before opening, the local files are checked (certificate signed by the robot's CA, within
its validity, the key is its key, its common name is the identity); after a failed open, a plain
TCP connection tells "no router there" from "the router is there and refused us".
"""

from __future__ import annotations

import socket
import ssl

import zenoh

from firmware_bridge.bus import certificates
from firmware_bridge.bus.profiles import Credentials, ProfileError, SessionProfile, check_router_endpoint


def _file_problems(credentials: Credentials, protocol: str) -> list[str]:
    found = []
    files = (("CA certificate", credentials.ca), ("certificate", credentials.certificate),
             ("private key", credentials.private_key), ("password file", credentials.password_file))
    for label, path in files:
        if path is not None and not path.is_file():
            found.append(f"the {label} {path} does not exist")
    if found:
        return found
    if protocol == "tls" and credentials.ca is None:
        found.append("a tls/ router endpoint needs the robot's CA certificate (ca in [bus])")
    if (credentials.certificate is None) != (credentials.private_key is None):
        found.append("a client certificate needs both certificate and private_key in [bus]")
    if credentials.certificate is not None and protocol != "tls":
        found.append("a client certificate only works with a tls/ router endpoint")
    if credentials.certificate is None and credentials.password_file is None:
        found.append(f"identity {credentials.identity!r} has neither a client certificate nor a password "
                     "file: the router would not know who this is")
    if credentials.certificate is not None and credentials.ca is not None:
        found += certificates.problems(credentials.certificate, credentials.private_key, credentials.ca,
                                       credentials.identity)
    return found


def _reachable(host: str, port: int, timeout: float = 2.0) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return True
    except OSError:
        return False


def _tls_problem(host: str, port: int, credentials: Credentials, timeout: float = 3.0) -> str | None:
    """Shake hands with the router ourselves (Python's ssl, the same files): None if TLS is fine,
    else what went wrong, in the words of whichever side refused."""
    context = ssl.create_default_context(ssl.Purpose.SERVER_AUTH, cafile=str(credentials.ca))
    if credentials.certificate is not None and credentials.private_key is not None:
        context.load_cert_chain(str(credentials.certificate), str(credentials.private_key))
    try:
        with socket.create_connection((host, port), timeout=timeout) as raw, \
                context.wrap_socket(raw, server_hostname=host) as tls:
            tls.settimeout(0.5)
            try:  # TLS 1.3 clients learn that the server refused their certificate on first read
                tls.recv(1)
            except (TimeoutError, ssl.SSLWantReadError):
                pass
    except ssl.SSLCertVerificationError as exc:
        return (f"the router's certificate does not check out against {credentials.ca} "
                f"({exc.verify_message}): it must be signed by the robot's CA and name {host}")
    except ssl.SSLError as exc:
        if credentials.certificate is None:
            return f"the router refused the TLS handshake ({exc.reason}): it wants a client certificate"
        return (f"the router refused the client certificate {credentials.certificate} ({exc.reason}): it "
                "is not signed by the CA the router trusts")
    except OSError:
        return None  # the connection itself failed: told apart elsewhere
    return None


def open_robot_session(profile: SessionProfile) -> zenoh.Session:
    assert profile.router is not None and profile.credentials is not None
    credentials = profile.credentials
    protocol, host, port = check_router_endpoint(profile.router)
    if found := _file_problems(credentials, protocol):
        raise ProfileError(f"cannot join the robot's bus as {credentials.identity!r}: " + "; ".join(found))
    try:
        return zenoh.open(profile.zenoh_config(rendezvous=False))
    except zenoh.ZError as exc:
        # Zenoh's text ends with the place in its own source: keep the sentence.
        detail = (str(exc).strip().splitlines() or ["no detail"])[0].split(" at /")[0][:200]
        if not _reachable(host, port):
            raise ProfileError(
                f"no router answers at {profile.router}: start it on the robot (`ease router --config "
                f"router.toml`) or check the address ({detail})") from None
        if protocol == "tls" and (problem := _tls_problem(host, port, credentials)) is not None:
            raise ProfileError(f"the router at {profile.router} refused {credentials.identity!r}: {problem} "
                               f"(Zenoh said: {detail})") from None
        if credentials.password_file is not None:
            problem = (f"most likely the password in {credentials.password_file} is not the one the router's "
                       f"users file holds for {credentials.identity!r}, or the router has no such user")
            if protocol == "tcp":
                problem += f" (or {host}:{port} is not the router's tcp/ endpoint but its tls/ one)"
        else:
            problem = (f"the router wants a password for {credentials.identity!r} and this node has no "
                       "password file")
        raise ProfileError(f"the router at {profile.router} refused {credentials.identity!r}: {problem} "
                           f"(Zenoh said: {detail})") from None
