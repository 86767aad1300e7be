"""The robot's router: a Zenoh session in router mode (`zenohd` is not on PyPI; a Python router
is a full one, with TLS, user/password and access control), the only door to the robot's bus.

It listens on the configured endpoints (TLS with client certificates, and/or TCP with a user
name and password), and applies the access-control table of `security.access_control`, default
deny. Multicast scouting is off; nothing is listened on that the config does not name.

Connections that never authenticate are kept cheap. Zenoh's TLS listener sleeps 100 ms after
every failed handshake (`TLS_ACCEPT_THROTTLE_TIME` in zenoh-link-tls, fixed when Zenoh is
compiled), accepting nobody meanwhile, so a TCP connection opened and closed against it costs
every other client 0.1 s: 12 a second lock everyone out for good, a burst of 200 for 20 s
(`benchmarks/bench_router_churn.py`). No Zenoh setting changes that sleep. So each tls/ endpoint
is served by a *gate* (`TlsGate`): a plain listener of ours on the public address that hands a
connection on to Zenoh (which listens on a loopback port of its own) only once its first bytes
are a TLS ClientHello record, and drops those that close, stall or send anything else without
Zenoh ever seeing them. The TLS session itself is end to end between the client and Zenoh (the
gate copies bytes and holds no key), so certificates, passwords and access control are as before.
Zenoh's own limits bound what a connection that gets through may hold: `HANDSHAKE_LIMITS`.
"""

from __future__ import annotations

import collections
import json
import logging
import selectors
import socket
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from firmware_bridge.bus import certificates, security
from firmware_bridge.bus.profiles import (
    LOOPBACK,
    ProfileError,
    apply_shared_settings,
    check_router_endpoint,
    free_port,
)
from firmware_bridge.bus.topics import DEFAULT_ROBOT, validate_robot_name

log = logging.getLogger(__name__)

#: Zenoh's limits on a connection that has not finished its handshakes (Zenoh's defaults in the
#: comments; key names from DEFAULT_CONFIG.json5 of the installed Zenoh, checked by a test):
HANDSHAKE_LIMITS = {
    # Zenoh's handshake (InitSyn .. OpenAck) once the link is up: two round trips, so 3 s is
    # generous even over a poor Wi-Fi. A connection that never speaks holds one of the router's
    # `accept_pending` (100) slots that long, and while all are held new clients are turned away
    # at once: 150 silent connections to a tcp/ endpoint kept every client out for the whole
    # 10 s with Zenoh's default, 3 s with this. (Over tls/ only a client with a certificate the
    # robot's CA signed gets this far.)
    "transport/unicast/accept_timeout": "3000",  # 10000
}
#: The TLS handshake of a connection the gate handed on, per tls/ endpoint (`#tls_handshake_timeout_ms`,
#: Zenoh's default 10000): a client that sent its ClientHello and then stalls holds one of the 64
#: handshakes the TLS listener runs at once that long (64 held lock everyone out). 5 s instead of
#: 10 s doubles the rate of such connections needed for that, up to where Zenoh's 0.1-s sleep after
#: each failed handshake locks everyone out anyway (10 a second); not shorter, as a stalled
#: listener then times out real clients' handshakes too (measured: 3 s did).
TLS_HANDSHAKE_TIMEOUT_MS = 5000
#: A new connection to a tls/ endpoint must send its whole first TLS record, a ClientHello, within
#: this many seconds, or the gate drops it (a TLS client sends it at once).
GATE_HELLO_S = 5.0
#: At most this many connections wait at the gate for their ClientHello; a newer one pushes the
#: oldest out (a real client waits there for a round trip, a flood's for up to GATE_HELLO_S).
GATE_MAX_PENDING = 256
#: How often the gate says how many connections it turned away (a warning in the router's log).
GATE_REPORT_S = 60.0
_MAX_RECORD = 16384 + 2048  # a TLS record's largest body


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
    #: Serve each tls/ endpoint through the gate (see the module's text). False: Zenoh listens
    #: there itself, and a flood of connections locks clients out (kept for measuring).
    gate: bool = True
    #: Zenoh's HANDSHAKE_LIMITS and TLS_HANDSHAKE_TIMEOUT_MS. False: Zenoh's defaults (for measuring).
    handshake_limits: bool = True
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

    def zenoh_config(self, listen: Sequence[str] | None = None) -> zenoh.Config:
        """The router's Zenoh config; `listen`: where Zenoh itself listens (default: the configured
        endpoints; `Router` gives the gates' loopback endpoints in place of the tls/ ones)."""
        endpoints = list(self.listen if listen is None else listen)
        if self.handshake_limits:
            endpoints = [f"{e}#tls_handshake_timeout_ms={TLS_HANDSHAKE_TIMEOUT_MS}"
                         if e.startswith("tls/") and "#" not in e else e for e in endpoints]
        config = zenoh.Config()
        config.insert_json5("mode", '"router"')
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("listen/endpoints", json.dumps(endpoints))
        config.insert_json5("connect/endpoints", "[]")
        if self.tls:
            config.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(self.ca)))
            config.insert_json5("transport/link/tls/listen_certificate", json.dumps(str(self.certificate)))
            config.insert_json5("transport/link/tls/listen_private_key", json.dumps(str(self.private_key)))
            config.insert_json5("transport/link/tls/enable_mtls", "true")
        if self.users_file is not None:
            config.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(self.users_file)))
        if self.handshake_limits:
            for key, value in HANDSHAKE_LIMITS.items():
                config.insert_json5(key, value)
        table = security.access_control(self.robot, by_username=self.users_file is not None,
                                        by_certificate=self.tls)
        config.insert_json5("access_control", json.dumps(table))
        apply_shared_settings(config, self.lease_ms, self.overrides)
        return config


def hello_verdict(data: bytes) -> bool | None:
    """Whether `data`, the first bytes a client sent, begin with a whole TLS record holding a
    ClientHello: True, False (they cannot), or None (not known until more bytes come)."""
    if data[:1] and data[0] != 0x16:  # a handshake record ...
        return False
    if data[1:2] and data[1] != 0x03:  # ... of TLS 1.0 to 1.3 (the record's version)
        return False
    if data[2:3] and data[2] > 0x04:
        return False
    if len(data) < 5:
        return None
    length = int.from_bytes(data[3:5], "big")
    if not 4 <= length <= _MAX_RECORD:
        return False
    if data[5:6] and data[5] != 0x01:  # whose first message is a ClientHello
        return False
    return True if len(data) >= 5 + length else None


class _Pending:
    __slots__ = ("data", "deadline")

    def __init__(self, deadline: float) -> None:
        self.data, self.deadline = bytearray(), deadline


class _Link:
    """A connection the gate handed on: bytes copied both ways between the client and Zenoh's
    loopback listener, one thread each way; when either side ends, so does the other."""

    def __init__(self, outer: socket.socket, first: bytes, inner: tuple[str, int],
                 done: Callable[[_Link], None]) -> None:
        self.outer, self._first, self._inner_address, self._done = outer, first, inner, done
        self.inner: socket.socket | None = None
        self._ended, self._lock = 0, threading.Lock()
        threading.Thread(target=self._start, name="router-gate-link", daemon=True).start()

    def _start(self) -> None:
        try:
            self.inner = socket.create_connection(self._inner_address, timeout=5.0)
            self.inner.settimeout(None)
            self.outer.setblocking(True)
            for sock in (self.inner, self.outer):
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.inner.sendall(self._first)
        except OSError:
            self._ended = 1
            self._end()
            return
        threading.Thread(target=self._pump, args=(self.inner, self.outer), name="router-gate-link",
                         daemon=True).start()
        self._pump(self.outer, self.inner)

    def _pump(self, source: socket.socket, target: socket.socket) -> None:
        buffer = bytearray(1 << 18)
        view = memoryview(buffer)
        try:
            while count := source.recv_into(buffer):
                target.sendall(view[:count])
            target.shutdown(socket.SHUT_WR)  # pass the end of the stream on
        except OSError:
            self.abort()
        self._end()

    def _end(self) -> None:
        with self._lock:
            self._ended += 1
            last = self._ended == 2
        if last:
            for sock in (self.outer, self.inner):
                if sock is not None:
                    sock.close()
            self._done(self)

    def abort(self) -> None:
        for sock in (self.outer, self.inner):
            if sock is not None:
                try:
                    sock.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass


class TlsGate:
    """The public side of a tls/ endpoint: accepts connections and hands each on to Zenoh's
    loopback listener once its first TLS record, a ClientHello, has arrived whole (see the
    module's text); `counts` says how many it passed and turned away, and why."""

    def __init__(self, host: str, port: int, *, hello_s: float = GATE_HELLO_S,
                 max_pending: int = GATE_MAX_PENDING) -> None:
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._server = socket.create_server((host, port), family=family, backlog=1024)
        self._server.setblocking(False)
        self.address = (host, port)
        self._hello_s, self._max_pending = hello_s, max_pending
        self._pending: dict[socket.socket, _Pending] = {}  # oldest first
        self._links: set[_Link] = set()
        self._links_lock = threading.Lock()
        self._stop = threading.Event()
        self._selector = selectors.DefaultSelector()
        self._inner: tuple[str, int] | None = None
        self._thread: threading.Thread | None = None
        self.counts: collections.Counter[str] = collections.Counter()

    def start(self, inner: tuple[str, int]) -> None:
        """Begin handing connections on to Zenoh listening at `inner`."""
        self._inner = inner
        self._selector.register(self._server, selectors.EVENT_READ)
        self._thread = threading.Thread(target=self._serve, name="router-gate", daemon=True)
        self._thread.start()

    @property
    def turned_away(self) -> int:
        return sum(count for reason, count in self.counts.items() if reason != "passed")

    def _serve(self) -> None:
        reported, last_report = 0, time.monotonic()
        while not self._stop.is_set():
            timeout = 0.2
            if self._pending:
                oldest = next(iter(self._pending.values()))
                timeout = min(timeout, max(0.0, oldest.deadline - time.monotonic()))
            for key, _ in self._selector.select(timeout):
                if key.fileobj is self._server:
                    self._accept()
                else:
                    self._read(key.fileobj)  # type: ignore[arg-type]
            now = time.monotonic()
            while self._pending:
                sock, pending = next(iter(self._pending.items()))
                if pending.deadline > now:
                    break
                self._drop(sock, "no ClientHello in time")
            if now - last_report >= GATE_REPORT_S:
                if (away := self.turned_away) > reported:
                    log.warning("the gate of tls/%s:%d turned away %d connection(s) in the last %.0f s that "
                                "sent no TLS ClientHello (%s)", *self.address, away - reported,
                                now - last_report, dict(self.counts))
                reported, last_report = away, now
        for sock in list(self._pending):
            self._drop(sock, "router stopping")
        self._selector.close()

    def _accept(self) -> None:
        for _ in range(64):  # then look at the pending ones again
            try:
                sock, _ = self._server.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # out of descriptors, say: the pending ones go first
                if self._pending:
                    self._drop(next(iter(self._pending)), "crowded out")
                return
            if len(self._pending) >= self._max_pending:
                self._drop(next(iter(self._pending)), "crowded out")
            sock.setblocking(False)
            self._pending[sock] = _Pending(time.monotonic() + self._hello_s)
            self._selector.register(sock, selectors.EVENT_READ)

    def _read(self, sock: socket.socket) -> None:
        pending = self._pending.get(sock)
        if pending is None:
            return
        try:
            data = sock.recv(4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._drop(sock, "closed before its ClientHello")
            return
        if not data:
            self._drop(sock, "closed before its ClientHello")
            return
        pending.data += data
        verdict = hello_verdict(bytes(pending.data))
        if verdict is None:
            return
        if verdict is False:
            self._drop(sock, "not TLS")
            return
        self._selector.unregister(sock)
        del self._pending[sock]
        self.counts["passed"] += 1
        assert self._inner is not None
        with self._links_lock:
            self._links.add(_Link(sock, bytes(pending.data), self._inner, self._forget))

    def _forget(self, link: _Link) -> None:
        with self._links_lock:
            self._links.discard(link)

    def _drop(self, sock: socket.socket, reason: str) -> None:
        self._pending.pop(sock, None)
        try:
            self._selector.unregister(sock)
        except (KeyError, ValueError):
            pass
        sock.close()
        self.counts[reason] += 1

    def stop_accepting(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5)
        self._server.close()

    def close(self) -> None:
        """Stop accepting and end every connection handed on."""
        self.stop_accepting()
        with self._links_lock:
            links = list(self._links)
        for link in links:
            link.abort()


class Router:
    """The router session; `run` blocks until `stop` is set."""

    def __init__(self, config: RouterConfig) -> None:
        config.check()
        self.config = config
        self.gates: list[TlsGate] = []
        public = [e for e in config.listen if e.startswith("tls/")] if config.gate else []
        try:
            for endpoint in public:
                _, host, port = check_router_endpoint(endpoint)
                self.gates.append(TlsGate(host, port))
        except OSError as exc:
            self._close_gates()
            raise ProfileError(f"the router cannot start on {', '.join(config.listen)}: "
                               f"{exc.strerror or exc}") from None
        for attempt in range(3):  # a loopback port found free may be taken before Zenoh binds it
            inner = {endpoint: free_port() for endpoint in public}
            listen = [f"tls/{LOOPBACK}:{inner[e]}" if e in inner else e for e in config.listen]
            try:
                self.session = zenoh.open(config.zenoh_config(listen))
                break
            except zenoh.ZError as exc:
                if not (inner and "Address already in use" in str(exc) and attempt < 2):
                    self._close_gates()
                    raise ProfileError(f"the router cannot start on {', '.join(config.listen)}: "
                                       f"{exc}") from None
        for gate, endpoint in zip(self.gates, public, strict=True):
            gate.start((LOOPBACK, inner[endpoint]))

    def _close_gates(self) -> None:
        for gate in self.gates:
            gate.close()

    def run(self, stop: threading.Event) -> None:
        stop.wait()

    def close(self) -> None:
        for gate in self.gates:
            gate.stop_accepting()
        try:
            self.session.close()
        except zenoh.ZError:  # clients that froze can make the close time out; we leave anyway
            pass
        self._close_gates()
