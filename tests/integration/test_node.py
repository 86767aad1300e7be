"""The node helper against real peer processes: newest-only delivery, liveliness, shutdown."""

from __future__ import annotations

import json
import os
import signal
import time

import pytest

from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

pytestmark = pytest.mark.integration

CONSUMER_PERIOD_S = 0.1  # a consumer three times slower than the 30 fps camera
ROUNDS = 20


def _consume_slowly(subscription) -> list[float]:
    """Age of each message at the moment the slow consumer takes it."""
    ages = []
    for _ in range(ROUNDS):
        item = subscription.recv(timeout=5)
        assert item is not None, "the camera stream stopped"
        ages.append((time.time_ns() - item.message.header.stamp_ns) / 1e9)
        time.sleep(CONSUMER_PERIOD_S)
    return ages


def test_newest_only_keeps_a_slow_consumer_on_recent_frames(spawn, profile) -> None:
    with Node("slow_consumer", profile=profile) as node:
        newest = node.subscribe(Topic.CAMERA_COLOR, newest_only=True)
        every = node.subscribe(Topic.CAMERA_COLOR, capacity=1024)
        spawn("publish", "--topics", "camera/color", "--rate", "30", "--duration", "60").wait_ready()
        assert newest.recv(timeout=20) is not None and every.recv(timeout=20) is not None
        newest_ages = _consume_slowly(newest)
        every_ages = _consume_slowly(every)
    # Newest-only: never older than one consumer period plus a few frame intervals.
    assert max(newest_ages) < CONSUMER_PERIOD_S + 0.3, newest_ages
    assert newest.dropped > 0
    # The same consumer on "every message" falls further behind each round (the contrast).
    assert every_ages[-1] > every_ages[0] + 0.5, every_ages
    assert every_ages[-1] > 3 * max(newest_ages)


def test_killing_a_process_removes_its_liveliness_token(spawn, profile) -> None:
    with Node("watcher", profile=profile) as node:
        changes: list[tuple[str, bool]] = []
        watcher = node.watch_nodes(lambda name, alive: changes.append((name, alive)))
        peer = spawn("node", "--name", "camera_driver", "--duration", "60")
        peer.wait_ready()
        assert watcher.wait_for(lambda alive: "camera_driver" in alive, timeout=20)
        assert "watcher" in watcher.alive  # our own token too
        os.kill(peer.process.pid, signal.SIGKILL)
        assert watcher.wait_for(lambda alive: "camera_driver" not in alive, timeout=20)
        assert ("camera_driver", False) in changes


def test_a_late_node_sees_tokens_declared_before_it_joined(spawn, profile) -> None:
    spawn("node", "--name", "base_driver", "--duration", "60").wait_ready()
    with Node("late", profile=profile) as node:
        watcher = node.watch_nodes()
        assert watcher.wait_for(lambda alive: "base_driver" in alive, timeout=20)


def test_close_does_not_hang_when_a_peer_is_frozen(spawn) -> None:
    frozen = spawn("subscribe", "--topics", "safety/estop", "--duration", "120")
    frozen.wait_ready()
    time.sleep(1.0)
    os.kill(frozen.process.pid, signal.SIGSTOP)
    try:
        flooder = spawn("flood", "--duration", "3", "--close-timeout", "1")
        flooder.wait_ready()
        assert flooder.process.wait(timeout=60) == 0, flooder.stderr_text()
        report = json.loads(flooder.lines[-1])
        assert report["sent"] > 0
        # Either Zenoh closed in time or we stopped waiting for it at the timeout.
        assert report["close_s"] < 1.0 + 0.5
    finally:
        os.kill(frozen.process.pid, signal.SIGCONT)


def test_invalid_payloads_are_counted_and_never_delivered(profile) -> None:
    from firmware_bridge.bus.messages import VelocityCommand
    from firmware_bridge.bus.profiles import open_session
    from firmware_bridge.bus.topics import spec

    with Node("strict", profile=profile) as node:
        commands = node.subscribe(Topic.BASE_CMD_VEL)
        raw = open_session(profile)  # a misbehaving peer that bypasses the contract
        try:
            key = spec(Topic.BASE_CMD_VEL).key()
            deadline = time.monotonic() + 20
            while commands.rejected == 0 and time.monotonic() < deadline:
                raw.put(key, b'{"linear_x": NaN}')
                assert commands.recv(timeout=0.1) is None  # never handed on
            raw.put(key, b"\x00" * 70_000)
            # The raw peer's put travels over TCP while the node's own publication below is
            # delivered in-process, so wait for the oversized one to arrive before sending it.
            deadline = time.monotonic() + 20
            while commands.rejected < 2 and time.monotonic() < deadline:
                assert commands.recv(timeout=0.1) is None
            node.publisher(Topic.BASE_CMD_VEL).publish(VelocityCommand(linear_x=0.1, angular_z=0.0))
            item = commands.recv(timeout=10)
        finally:
            raw.close()
    assert item is not None and item.message.linear_x == 0.1
    assert commands.rejected >= 2
    assert commands.last_error is not None and commands.last_error.topic == "base/cmd_vel"
    assert "exceeds" in commands.last_error.problem
