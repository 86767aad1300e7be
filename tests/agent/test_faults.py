"""Fault injection with real processes: the twin (its base behind the same `BaseSafety` as the
robot's driver) and the agent, each its own process, over real Zenoh. The agent is killed
(SIGKILL) and frozen (SIGSTOP) while the base moves; the camera (the twin) is killed and comes
back. The base must stop by its watchdog, the others must notice a frozen agent within a short
lease, and the agent must hold while frames are missing and resume when they return."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
from waiting import wait_for

from firmware_bridge.bus.messages import AgentState
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.profiles import SessionProfile
from firmware_bridge.bus.topics import Topic

WATCHDOG_S = 0.5  # BaseSafety's default, the twin's and the drivers'
MOVING = 0.02  # m/s or rad/s of measured odometry that count as the base moving


def moving(odometry) -> bool:  # type: ignore[no-untyped-def]
    return abs(odometry.linear_x) > MOVING or abs(odometry.angular_z) > MOVING


def latest(subscription, timeout: float = 1.0):  # type: ignore[no-untyped-def]
    """The newest message within `timeout`, draining any older ones."""
    item, deadline = None, time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = subscription.recv(timeout=0.05)
        if got is not None:
            item = got
            while (newer := subscription.recv(0)) is not None:
                item = newer
            return item.message
    return None


def seconds_until_still(odometry, started: float, timeout: float = 10.0) -> float:  # type: ignore[no-untyped-def]
    """Seconds from `started` to the first odometry of a base at rest (no motion for 0.3 s)."""
    still_since = None
    deadline = started + timeout
    while time.monotonic() < deadline:
        item = odometry.recv(timeout=0.1)
        if item is None:
            continue
        if moving(item.message):
            still_since = None
        elif still_since is None:
            still_since = time.monotonic()
        elif time.monotonic() - still_since >= 0.3:
            return still_since - started
    raise AssertionError("the base did not come to rest")


def wait_until_the_agent_drives(odometry, agent, seconds: float = 150.0) -> None:  # type: ignore[no-untyped-def]
    assert wait_for(lambda: (m := latest(odometry, 0.5)) is not None and moving(m), seconds, poll=0.1), \
        agent.stderr_text()[-2000:]


def lease_config(tmp_path: Path, lease_ms: int) -> Path:
    config = tmp_path / "bus.toml"
    config.write_text(f"[bus]\nlease_ms = {lease_ms}\n")
    return config


@pytest.mark.timeout(420)
def test_the_camera_goes_and_comes_back_then_a_killed_agent_leaves_the_base_stopped(
        spawn, profile, small_checkpoint) -> None:
    with Node("test_watcher", profile=profile, announce=False) as node:
        odometry = node.subscribe(Topic.BASE_ODOMETRY, capacity=2000)
        status = node.subscribe(Topic.AGENT_STATUS, capacity=100)
        twin = spawn("twin", "--scenario", "room", "--seed", "3", ease=True)
        agent = spawn("agent", "--checkpoint", str(small_checkpoint), "--stale-frame-s", "0.5", ease=True)
        agent.wait_ready(150)
        wait_until_the_agent_drives(odometry, agent)

        # The camera dies (the twin with it): the agent holds and says why ...
        twin.terminate()
        assert wait_for(lambda: (s := latest(status, 1.5)) is not None and s.state == AgentState.HOLDING
                        and "stale_frames" in s.reason, 15)
        # ... and drives again once frames return, without being restarted.
        spawn("twin", "--scenario", "room", "--seed", "3", ease=True)
        resumed = wait_for(lambda: (s := latest(status, 1.5)) is not None and s.state == AgentState.RUNNING,
                           60)
        assert resumed, agent.stderr_text()[-2000:]
        wait_until_the_agent_drives(odometry, agent, 60)
        assert agent.process.poll() is None

        # The agent is killed outright while the base moves: no last stop is ever sent.
        base_status = node.subscribe(Topic.BASE_STATUS, capacity=20)
        before = latest(base_status, 3.0)
        assert before is not None
        os.kill(agent.process.pid, signal.SIGKILL)
        killed_at = time.monotonic()
        rest_s = seconds_until_still(odometry, killed_at)
        # The watchdog commands the stop at WATCHDOG_S; the rest is the base's deceleration limit
        # and the odometry's own filtering.
        print(f'killed: at rest after {rest_s:.2f} s')
        assert rest_s < WATCHDOG_S + 1.5, rest_s
        stopped = latest(base_status, 3.0)
        assert stopped is not None and stopped.counters["watchdog_stops"] > before.counters["watchdog_stops"]


@pytest.mark.timeout(300)
def test_a_frozen_agent_stops_the_base_and_a_short_lease_tells_the_others(
        spawn, bus_port, small_checkpoint, tmp_path: Path) -> None:
    config = lease_config(tmp_path, 1000)
    watcher_profile = SessionProfile(rendezvous_port=bus_port, lease_ms=1000)
    with Node("test_watcher", profile=watcher_profile, announce=False) as node:
        odometry = node.subscribe(Topic.BASE_ODOMETRY, capacity=2000)
        nodes = node.watch_nodes()
        spawn("twin", "--scenario", "room", "--seed", "3", "--config", str(config), ease=True)
        agent = spawn("agent", "--checkpoint", str(small_checkpoint), "--config", str(config), ease=True)
        agent.wait_ready(150)
        assert nodes.wait_for(lambda alive: "agent" in alive, 30)
        wait_until_the_agent_drives(odometry, agent)
        os.kill(agent.process.pid, signal.SIGSTOP)
        try:
            frozen_at = time.monotonic()
            rest_s = seconds_until_still(odometry, frozen_at)
            assert rest_s < WATCHDOG_S + 1.5, rest_s
            assert nodes.wait_for(lambda alive: "agent" not in alive, 10)  # the lease ran out
            gone_s = time.monotonic() - frozen_at
            print(f'frozen: at rest after {rest_s:.2f} s, gone after {gone_s:.2f} s')
            assert gone_s < 8.0  # the default 10 s lease would take longer than this
        finally:
            os.kill(agent.process.pid, signal.SIGCONT)
