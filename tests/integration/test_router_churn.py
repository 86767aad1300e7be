"""Connection churn against the robot's router: raw TCP connections opened and closed by the
hundred must not lock authenticated clients out (the gate in front of Zenoh's TLS listener, Zenoh's
handshake limits, the client's retries), and a session that cannot be opened is explained for
what it is: a busy router is not called a wrong password."""

from __future__ import annotations

import json
import logging
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import pytest
from peers import Peer, start_router_process

from ease_cli.options import bus_options, load_config
from firmware_bridge.bus import router as router_module
from firmware_bridge.bus.profiles import Credentials, ProfileError, SessionProfile, free_port
from firmware_bridge.bus.robot_session import open_robot_session
from firmware_bridge.bus.router import RouterConfig, hello_verdict


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("churn") / "certs"
    command = [sys.executable, "-m", "ease_cli.main", "certs", "--out", str(folder), "--passwords"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return folder


def profile(folder: Path, identity: str, port: int) -> SessionProfile:
    path = folder / f"{identity}.toml"
    args = type("Args", (), {"config": path, "robot": None, "profile": None, "port": None})()
    loaded = bus_options(args, load_config(path)).session_profile()  # type: ignore[arg-type]
    return replace(loaded, router=f"tls/127.0.0.1:{port}")


@pytest.fixture
def start_router(certs: Path) -> Iterator[Callable[[str], int]]:
    """`ease router` on a port of its own, with extra [router] lines; returns the port."""
    started: list[Peer] = []

    def start(extra: str = "") -> int:
        port = free_port()
        text = (certs / "router.toml").read_text().replace("tls/127.0.0.1:7448", f"tls/127.0.0.1:{port}")
        config = certs / f"router-{port}.toml"
        config.write_text(text + extra)
        started.append(start_router_process(config))
        return port

    yield start
    for router in started:
        router.stop()


class Churn:
    """Raw TCP connections to `port`, each closed at once without a byte: a burst, then a rate."""

    def __init__(self, port: int, burst: int = 200, rate_hz: float = 12.0) -> None:
        self.port, self.made = port, 0
        self._stop = threading.Event()
        for _ in range(burst):
            self._one()
        self._thread = threading.Thread(target=self._run, args=(rate_hz,), daemon=True)
        self._thread.start()

    def _one(self) -> None:
        try:
            socket.create_connection(("127.0.0.1", self.port), timeout=2.0).close()
            self.made += 1
        except OSError:
            pass

    def _run(self, rate_hz: float) -> None:
        while not self._stop.wait(1.0 / rate_hz):
            self._one()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)


def test_the_routers_handshake_limits_are_zenoh_settings_it_accepts(tmp_path: Path) -> None:
    users = tmp_path / "users.txt"
    users.write_text("agent:secret\n")
    config = RouterConfig(listen=("tls/127.0.0.1:7448",), users_file=users).zenoh_config()
    for key, value in router_module.HANDSHAKE_LIMITS.items():  # an unknown key would have raised
        assert json.loads(config.get_json(key)) == int(value)
    assert json.loads(config.get_json("transport/unicast/accept_timeout")) < 10_000  # Zenoh's default
    assert json.loads(config.get_json("listen/endpoints")) == [
        f"tls/127.0.0.1:7448#tls_handshake_timeout_ms={router_module.TLS_HANDSHAKE_TIMEOUT_MS}"]
    old = RouterConfig(listen=("tls/127.0.0.1:7448",), users_file=users,
                       handshake_limits=False).zenoh_config()
    assert json.loads(old.get_json("transport/unicast/accept_timeout")) == 10_000
    assert json.loads(old.get_json("listen/endpoints")) == ["tls/127.0.0.1:7448"]


def test_the_gate_passes_a_tls_client_hello_and_nothing_else() -> None:
    hello = bytes([0x16, 0x03, 0x01, 0x00, 0x08, 0x01]) + bytes(7)
    assert hello_verdict(hello) is True
    assert hello_verdict(hello[:3]) is None and hello_verdict(hello[:-1]) is None  # not whole yet
    assert hello_verdict(b"") is None
    assert hello_verdict(b"GET / HTTP/1.1\r\n") is False
    assert hello_verdict(bytes([0x16, 0x03, 0x01, 0x00, 0x08, 0x02])) is False  # a ServerHello
    assert hello_verdict(bytes([0x16, 0x03, 0x01, 0xff, 0xff])) is False  # no record is that long
    assert hello_verdict(bytes([0x15, 0x03, 0x03])) is False  # an alert


@pytest.mark.timeout(240)
def test_an_authenticated_client_opens_while_raw_connections_churn_the_router(
        certs: Path, start_router: Callable[[str], int]) -> None:
    # Both routers first: this process opens no Zenoh session before it has started its children.
    old = start_router("gate = false\nhandshake_limits = false\n")
    new = start_router("")
    # The churn locks clients out of a router whose TLS listener Zenoh serves itself (it sleeps
    # 0.1 s after each failed handshake: 200 closed connections are 20 s, the open timeout 10 s),
    # and the refusal says the router is busy, not that the password is wrong ...
    churn = Churn(old)
    try:
        with pytest.raises(ProfileError) as refused:
            open_robot_session(profile(certs, "viewer", old), attempts=1)
    finally:
        churn.stop()
    message = str(refused.value)
    assert "busy" in message and "password in" not in message, message
    assert churn.made >= 200
    # ... while the gate keeps the same churn from Zenoh: every client opens, at once or on a retry.
    churn = Churn(new)
    try:
        for _ in range(3):
            session = open_robot_session(profile(certs, "viewer", new))
            session.close()
            time.sleep(0.5)
    finally:
        churn.stop()
    assert churn.made >= 200
    # A refused password is still told as one, and at once: it is not retried as a busy router is.
    wrong = certs / "wrong.password"
    wrong.write_text("not-it\n")
    agent = profile(certs, "agent", new)
    assert agent.credentials is not None
    started = time.monotonic()
    with pytest.raises(ProfileError, match="is not the one the router's users file holds"):
        open_robot_session(replace(agent, credentials=replace(agent.credentials, password_file=wrong)))
    assert time.monotonic() - started < 8.0  # well within one 10-s open timeout, so no retry


@contextmanager
def silent_listener() -> Iterator[int]:
    """A port that takes TCP connections and never says a word: a router too busy to answer."""
    server = socket.create_server(("127.0.0.1", 0))
    server.settimeout(0.2)
    held: list[socket.socket] = []
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except TimeoutError:
                pass

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield server.getsockname()[1]
    finally:
        stop.set()
        thread.join(5)
        for sock in held:
            sock.close()
        server.close()


@pytest.mark.timeout(120)
def test_a_router_that_takes_connections_but_never_answers_is_called_busy_not_a_wrong_password(
        certs: Path, caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.WARNING, logger="firmware_bridge.bus.robot_session")
    with silent_listener() as port:
        agent = profile(certs, "agent", port)
        started = time.monotonic()
        with pytest.raises(ProfileError) as tls:
            open_robot_session(agent, attempts=2, open_timeout_ms=1500)
        message = str(tls.value)
        assert "did not finish a TLS handshake" in message and "busy" in message, message
        assert "2 attempts" in message and "password in" not in message, message
        assert "trying again" in caplog.text  # the timed-out attempt was repeated ...
        assert time.monotonic() - started >= 2 * 1.5  # ... after each had its whole timeout
        # Passwords alone, over tcp/: no TLS to probe; the timing tells a timeout from a refusal.
        assert agent.credentials is not None
        tcp = SessionProfile(name="robot", router=f"tcp/127.0.0.1:{port}", credentials=Credentials(
            "agent", password_file=agent.credentials.password_file))
        with pytest.raises(ProfileError) as timed_out:
            open_robot_session(tcp, attempts=1, open_timeout_ms=1500)
        message = str(timed_out.value)
        assert "timed out" in message and "busy" in message and "password in" not in message, message
    # And with nobody there at all, the old answer, at once and without retrying.
    started = time.monotonic()
    with pytest.raises(ProfileError, match="no router answers at"):
        open_robot_session(profile(certs, "agent", free_port()), open_timeout_ms=1500)
    assert time.monotonic() - started < 1.5 * 0.8 + 2.5
