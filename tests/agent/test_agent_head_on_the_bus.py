"""`ease agent --head` against the twin over real Zenoh: the agent's pan commands reach the twin,
whose camera head turns after a person walking off to the side, the person kept in view."""

from __future__ import annotations

import math

import pytest
from waiting import collect, publish_for, wait_for

from firmware_bridge.bus.messages import EmergencyStop
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

WATCH_S = 8.0


@pytest.mark.timeout(300)
def test_the_agent_turns_the_twins_head_after_a_person(spawn, profile) -> None:
    with Node("test_watcher", profile=profile, announce=False) as node:
        truths = node.subscribe(Topic.SIM_GROUND_TRUTH, capacity=2000)
        heads = node.subscribe(Topic.PAN_TILT_COMMAND, capacity=2000)
        joints = node.subscribe(Topic.ARM_JOINT_STATES, newest_only=True)
        status = node.subscribe(Topic.AGENT_STATUS, capacity=100)
        agent = spawn("agent", "--threads", "1", "--head", ease=True)
        agent.wait_ready(120)
        spawn("twin", "--scenario", "room", "--seed", "11", "--target-bearing", "0", "--target-heading",
              "90", "--target-actions", "walk", ease=True)
        assert wait_for(lambda: any(m.frames_processed >= 5 for m in collect(status, 0.5)), timeout=120), \
            agent.stderr_text()[-2000:]
        seen = collect(truths, WATCH_S)
        commands = collect(heads, 0.1)
        received = joints.recv(timeout=5)
        # Under an emergency stop the head holds still too: no pan command at all.
        publish_for(node.publisher(Topic.SAFETY_ESTOP), EmergencyStop(engaged=True, source="test"), 1.0)
        collect(heads, 0.3)  # what was decided before the stop arrived
        collect(status, 0.1)
        held = collect(heads, 1.5)
        during = collect(status, 2.5)  # still under the latched stop: statuses each second
    assert commands, agent.stderr_text()[-2000:]
    assert max(c.pan for c in commands) > 0.1  # it looked left, where the person went
    assert all(c.tilt == 0.0 for c in commands)  # level
    assert received is not None
    state = received.message
    pan = state.positions[list(state.names).index("pan")]
    assert math.isclose(pan, commands[-1].pan, abs_tol=0.1)  # the twin's head went where it was told
    assert sum(t.target_in_view for t in seen) / len(seen) >= 0.8
    assert held == []
    assert during and during[-1].frames_processed > during[0].frames_processed  # still deciding


def test_head_needs_the_focus_steering(spawn) -> None:
    agent = spawn("agent", "--head", "--steer", "policy", ease=True)
    assert agent.process.wait(60) == 2
    assert "--head needs --steer focus" in agent.stderr_text()
