"""Opening a client session on the robot profile, and saying why the router refused one.

Zenoh's own error for a refused session is "Unable to connect to any of [...]" whether nothing
listens there, the TLS handshake failed, the password was wrong or the attempt timed out. The
causes are told apart here: before opening, the local files are checked (certificate signed by
the robot's CA, within its validity, the key is its key, its common name is the identity); after
a failed open, how long it took (a refused certificate or password is answered at once, a router
too busy to answer lets Zenoh's `open_timeout` run out), a plain TCP connection ("no router
there") and a TLS handshake of our own (refused, or not finished in time: the router is busy)
tell the rest. An attempt that failed because the router is there but busy (it timed out, or our
TLS handshake does not finish) is tried again (`OPEN_ATTEMPTS`), so a client waits out a router
that is briefly swamped instead of failing at once; a refusal is reported at once.
"""

from __future__ import annotations

import json
import logging
import socket
import ssl
import time
from dataclasses import dataclass

import zenoh

from firmware_bridge.bus import certificates
from firmware_bridge.bus.profiles import Credentials, ProfileError, SessionProfile, check_router_endpoint

log = logging.getLogger(__name__)

#: Attempts at opening a session while each one times out with the router there (a refusal, or
#: no router at all, is reported at once). Each lasts Zenoh's transport/unicast/open_timeout.
OPEN_ATTEMPTS = 3
#: Zenoh's default transport/unicast/open_timeout in ms, where the config does not say.
DEFAULT_OPEN_TIMEOUT_MS = 10_000
#: An attempt that failed after this share of the open timeout timed out (a refusal takes ms).
TIMED_OUT_SHARE = 0.8
#: How long our own TLS handshake with the router may take before it counts as not answered.
TLS_PROBE_S = 3.0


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


@dataclass(frozen=True)
class TlsProbe:
    """What our own TLS handshake with the router found: "ok", "refused" (with the reason, in the
    words of whichever side refused), "timeout" (the router took the connection but did not
    finish the handshake in time) or "unreachable"."""

    outcome: str
    problem: str = ""


def _tls_probe(host: str, port: int, credentials: Credentials, timeout: float = TLS_PROBE_S) -> TlsProbe:
    """Shake hands with the router ourselves (Python's ssl, the same files)."""
    context = ssl.create_default_context(ssl.Purpose.SERVER_AUTH, cafile=str(credentials.ca))
    if credentials.certificate is not None and credentials.private_key is not None:
        context.load_cert_chain(str(credentials.certificate), str(credentials.private_key))
    try:
        raw = socket.create_connection((host, port), timeout=timeout)
    except OSError:
        return TlsProbe("unreachable")
    try:
        with raw, context.wrap_socket(raw, server_hostname=host) as tls:
            tls.settimeout(0.5)
            try:  # TLS 1.3 clients learn that the server refused their certificate on first read
                tls.recv(1)
            except (TimeoutError, ssl.SSLWantReadError):
                pass
    except ssl.SSLCertVerificationError as exc:
        return TlsProbe("refused", f"the router's certificate does not check out against {credentials.ca} "
                                   f"({exc.verify_message}): it must be signed by the robot's CA and name "
                                   f"{host}")
    except ssl.SSLError as exc:
        if credentials.certificate is None:
            return TlsProbe("refused", f"the router refused the TLS handshake ({exc.reason}): it wants a "
                                       "client certificate")
        return TlsProbe("refused", f"the router refused the client certificate {credentials.certificate} "
                                   f"({exc.reason}): it is not signed by the CA the router trusts")
    except TimeoutError:
        return TlsProbe("timeout")
    except OSError as exc:  # reset or closed mid-handshake: it did not refuse us in words
        return TlsProbe("unreachable", str(exc))
    return TlsProbe("ok")


def _open_timeout_s(config: zenoh.Config) -> float:
    try:
        return float(json.loads(config.get_json("transport/unicast/open_timeout"))) / 1e3
    except (zenoh.ZError, ValueError, TypeError):
        return DEFAULT_OPEN_TIMEOUT_MS / 1e3


def explain_failure(profile: SessionProfile, detail: str, *, timed_out: bool, timeout_s: float,
                    attempts: int) -> str:
    """Why the router did not give `profile` a session, in words: what the probes and the timing
    of Zenoh's failure (`timed_out`: it took about the whole open timeout) tell apart."""
    assert profile.router is not None and profile.credentials is not None
    credentials = profile.credentials
    protocol, host, port = check_router_endpoint(profile.router)
    said = f"(Zenoh said: {detail})"
    tried = f"{attempts} attempt{'s' if attempts > 1 else ''} of {timeout_s:g} s"
    if not _reachable(host, port):
        return (f"no router answers at {profile.router}: start it on the robot (`ease router --config "
                f"router.toml`) or check the address ({detail})")
    probe = _tls_probe(host, port, credentials) if protocol == "tls" else TlsProbe("ok")
    if probe.outcome == "refused":
        return f"the router at {profile.router} refused {credentials.identity!r}: {probe.problem} {said}"
    if probe.outcome == "timeout":
        return (f"could not open a session with the router at {profile.router} as {credentials.identity!r} "
                f"({tried}{', timed out' if timed_out else ''}): the router takes connections but did not "
                f"finish a TLS handshake within {TLS_PROBE_S:g} s, so it is busy or stalled (a flood of "
                "connections does this); the certificate and password were not refused, as far as can be "
                f"told {said}")
    if timed_out:
        handshake = "its TLS handshake works, but " if protocol == "tls" else ""
        return (f"could not open a session with the router at {profile.router} as {credentials.identity!r} "
                f"({tried}, timed out): the router is there, {handshake}Zenoh's handshake did not "
                "finish in time, so it is busy or stalled; a wrong password or certificate is refused at "
                f"once, so neither is the likely cause {said}")
    if credentials.password_file is not None:
        problem = (f"most likely the password in {credentials.password_file} is not the one the router's "
                   f"users file holds for {credentials.identity!r}, or the router has no such user")
        if protocol == "tcp":
            problem += (f" (or {host}:{port} is not the router's tcp/ endpoint but its tls/ one, or the "
                        "router is turning every new connection away for a few seconds, as 100 connections "
                        "that never speak make it do: over tcp/ the two are answered alike)")
    else:
        problem = (f"the router wants a password for {credentials.identity!r} and this node has no "
                   "password file")
    return f"the router at {profile.router} refused {credentials.identity!r}: {problem} {said}"


def _busy(profile: SessionProfile, timed_out: bool) -> bool:
    """Whether a failed attempt is worth repeating: the router is there but did not answer in time
    (Zenoh's attempt timed out, or our own TLS handshake does not finish), rather than refused us."""
    assert profile.router is not None and profile.credentials is not None
    protocol, host, port = check_router_endpoint(profile.router)
    if not _reachable(host, port):
        return False
    if timed_out:
        return True
    return protocol == "tls" and _tls_probe(host, port, profile.credentials).outcome == "timeout"


def open_robot_session(profile: SessionProfile, *, attempts: int = OPEN_ATTEMPTS,
                       open_timeout_ms: int | None = None) -> zenoh.Session:
    """A client session with the robot's router; ProfileError saying why if there is none.
    An attempt that times out with the router there is repeated, up to `attempts` in all;
    `open_timeout_ms` replaces Zenoh's open timeout (default 10 s) for each attempt."""
    assert profile.router is not None and profile.credentials is not None
    credentials = profile.credentials
    protocol, host, port = check_router_endpoint(profile.router)
    if found := _file_problems(credentials, protocol):
        raise ProfileError(f"cannot join the robot's bus as {credentials.identity!r}: " + "; ".join(found))
    attempt = 0
    while True:
        attempt += 1
        config = profile.zenoh_config(rendezvous=False)
        if open_timeout_ms is not None:
            config.insert_json5("transport/unicast/open_timeout", str(int(open_timeout_ms)))
        timeout_s = _open_timeout_s(config)
        started = time.monotonic()
        try:
            return zenoh.open(config)
        except zenoh.ZError as exc:
            # Zenoh's text ends with the place in its own source: keep the sentence.
            detail = (str(exc).strip().splitlines() or ["no detail"])[0].split(" at /")[0][:200]
        timed_out = time.monotonic() - started >= TIMED_OUT_SHARE * timeout_s
        if attempt >= attempts or not _busy(profile, timed_out):
            break
        log.warning("the router at %s gave no session (attempt %d of %d, %s): it is there but busy; trying "
                    "again", profile.router, attempt, attempts,
                    f"timed out after {timeout_s:g} s" if timed_out else "its TLS handshake does not finish")
    raise ProfileError(explain_failure(profile, detail, timed_out=timed_out, timeout_s=timeout_s,
                                       attempts=attempt))
