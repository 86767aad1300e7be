"""Shared fixtures: a private Zenoh rendezvous port per test, and peer processes on it."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from firmware_bridge.bus.profiles import PORT_ENV, SessionProfile, free_port

SUPPORT = Path(__file__).parent / "support"


class Peer:
    """A subprocess whose stdout lines are collected in the background."""

    def __init__(self, args: list[str], env: dict[str, str]) -> None:
        self.process = subprocess.Popen(
            args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )
        self.lines: list[str] = []
        self._ready = threading.Event()
        self._changed = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            with self._changed:
                self.lines.append(line.rstrip("\n"))
                self._changed.notify_all()
            if line.startswith("ready"):
                self._ready.set()

    def wait_ready(self, timeout: float = 30.0) -> None:
        if not self._ready.wait(timeout):
            raise AssertionError(f"peer not ready: {self.stderr_text()}")

    def wait_lines(self, predicate: Callable[[list[str]], bool], timeout: float) -> bool:
        with self._changed:
            return self._changed.wait_for(lambda: predicate(self.lines), timeout)

    def stderr_text(self) -> str:
        if self.process.poll() is None:
            return "(still running)"
        assert self.process.stderr is not None
        return self.process.stderr.read()

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait(10)


@pytest.fixture
def bus_port(monkeypatch: pytest.MonkeyPatch) -> int:
    """A rendezvous port of this test's own; subprocesses inherit it via the environment."""
    port = free_port()
    monkeypatch.setenv(PORT_ENV, str(port))
    return port


@pytest.fixture
def profile(bus_port: int) -> SessionProfile:
    return SessionProfile(rendezvous_port=bus_port)


@pytest.fixture
def spawn(bus_port: int) -> Iterator[Callable[..., Peer]]:
    """Start `tests/support/peer.py MODE ...` or `ease ...` as separate processes."""
    peers: list[Peer] = []
    env = {**os.environ, PORT_ENV: str(bus_port), "PYTHONUNBUFFERED": "1"}

    def start(*args: str, ease: bool = False) -> Peer:
        if ease:
            command = [sys.executable, "-m", "ease_cli.main", *args]
        else:
            command = [sys.executable, str(SUPPORT / "peer.py"), args[0], "--port", str(bus_port),
                       *args[1:]]
        peer = Peer(command, env)
        peers.append(peer)
        return peer

    yield start
    for peer in peers:
        peer.stop()
