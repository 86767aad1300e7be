"""Fuzzing the agent's subscribers in a real process: bad camera frames, bad base sensor
messages and bad emergency stops over real Zenoh. The agent must not crash, must keep holding
(a bad frame is not a frame: it never turns into a command to move), must keep reporting its
status, and must log what it refused."""

from __future__ import annotations

import time

import numpy as np
import pytest
from fuzz import RawPutter, put_bad_payloads
from waiting import wait_for

from firmware_bridge.bus.messages import AgentState, RawImage
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

INPUTS = [Topic.CAMERA_COLOR, Topic.BASE_SENSORS, Topic.SAFETY_ESTOP]


@pytest.mark.timeout(300)
def test_bad_inputs_never_make_the_agent_move_or_fall_over(spawn, profile, small_checkpoint) -> None:
    with Node("fuzzer", profile=profile, announce=False) as node:
        commands = node.subscribe(Topic.BASE_CMD_VEL, capacity=5000)
        status = node.subscribe(Topic.AGENT_STATUS, capacity=100)
        agent = spawn("agent", "--checkpoint", str(small_checkpoint), ease=True)
        agent.wait_ready(150)
        putter = RawPutter(node, INPUTS)
        put_bad_payloads(putter, INPUTS, examples=6, min_size=20, max_size=50, pause_s=0.01)
        time.sleep(1.5)
        assert agent.process.poll() is None, agent.stderr_text()[-3000:]
        received = [i.message for i in iter(lambda: commands.recv(0), None)]
        assert len(received) > 30  # the agent kept commanding (stops) at its tick the whole time
        assert all(c.linear_x == 0 and c.angular_z == 0 for c in received)
        reports = [i.message for i in iter(lambda: status.recv(0), None)]
        assert reports and reports[-1].state == AgentState.HOLDING and reports[-1].frames_processed == 0
        assert "stale_frames" in reports[-1].reason or "base_gone" in reports[-1].reason
        assert wait_for(lambda: "rejected" in agent.stderr_text(), 5)
        for topic in INPUTS:  # each subscription logged its own, naming the topic
            assert topic.value in agent.stderr_text(), topic
        assert "Traceback" not in agent.stderr_text() and putter.malformed.total() >= 120
        # The same agent takes good frames after all that (so "none processed" above meant refused).
        camera = node.publisher(Topic.CAMERA_COLOR)
        frame = RawImage.from_array(np.full((224, 224, 3), 90, dtype=np.uint8))
        for _ in range(30):
            camera.publish(frame)
            time.sleep(1 / 30)
        def processed() -> bool:
            return any(i.message.frames_processed > 0 for i in iter(lambda: status.recv(0.2), None))

        assert wait_for(processed, 10), agent.stderr_text()[-2000:]
