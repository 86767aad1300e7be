"""Shared fixtures: a private Zenoh rendezvous port per test, and peer processes on it."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from peers import Peer

from firmware_bridge.bus.profiles import PORT_ENV, SessionProfile, free_port

SUPPORT = Path(__file__).parent / "support"


def pytest_report_header() -> str:
    """Which float kernels this run's numbers come from (`make test` runs the learning tests
    again under ATEN_CPU_CAPABILITY=default)."""
    import torch

    return (f"torch CPU kernels: {torch.backends.cpu.get_cpu_capability()} "
            f"(ATEN_CPU_CAPABILITY={os.environ.get('ATEN_CPU_CAPABILITY', 'unset')})")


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


@pytest.fixture
def start_driver(bus_port: int) -> Iterator[Callable[..., Peer]]:
    """Start `python -m drivers.locobot.run DRIVER --config FILE` on this test's bus (for an
    emulated CANopen base, `ease_cli.emulated_can`, which hosts the drives, as `ease drive` does)."""
    from drivers.locobot.config import load_drive_config
    from ease_cli.emulated_can import needs_emulated_drives

    peers: list[Peer] = []
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}

    def start(driver: str, config: Path) -> Peer:
        emulated_can = driver == "base" and needs_emulated_drives(load_drive_config(config))
        module = "ease_cli.emulated_can" if emulated_can else "drivers.locobot.run"
        peer = Peer([sys.executable, "-m", module, driver, "--config", str(config),
                     "--port", str(bus_port)], env)
        peers.append(peer)
        return peer

    yield start
    for peer in peers:
        peer.terminate()
