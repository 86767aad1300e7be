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

from firmware_bridge.bus.messages import AgentState, AgentStatus, Header, RawImage
from firmware_bridge.bus.messages.images import RAW_ENCODINGS
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

INPUTS = [Topic.CAMERA_COLOR, Topic.BASE_SENSORS, Topic.SAFETY_ESTOP]
#: Read only with a colour frame (each takes the depth of its stamp): its rejections are logged
#: once good colour frames come.
DEPTH = Topic.CAMERA_DEPTH


@pytest.mark.timeout(300)
def test_bad_inputs_never_make_the_agent_move_or_fall_over(spawn, profile, small_checkpoint) -> None:
    with Node("fuzzer", profile=profile, announce=False) as node:
        commands = node.subscribe(Topic.BASE_CMD_VEL, capacity=5000)
        status = node.subscribe(Topic.AGENT_STATUS, capacity=100)
        agent = spawn("agent", "--checkpoint", str(small_checkpoint), ease=True)
        agent.wait_ready(150)
        putter = RawPutter(node, [*INPUTS, DEPTH])
        put_bad_payloads(putter, [*INPUTS, DEPTH], examples=6, min_size=20, max_size=50, pause_s=0.01)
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
        reports = []

        def processed() -> bool:
            reports.extend(i.message for i in iter(lambda: status.recv(0.2), None))
            return any(report.frames_processed > 0 for report in reports)

        assert wait_for(processed, 10), agent.stderr_text()[-2000:]
        # Those frames came without depth (the bad depth payloads were no depth): each went on
        # with the image alone, counted; the bad payloads were logged, naming their topic.
        last = reports[-1]
        assert last.interventions["frames_without_depth"] == last.frames_processed, last
        assert wait_for(lambda: DEPTH.value in agent.stderr_text(), 5), agent.stderr_text()[-2000:]
        assert "Traceback" not in agent.stderr_text()


def _frame_in(encoding: str, width: int, height: int, *, padding: int = 0) -> RawImage:
    """A schema-valid frame of any raw encoding and size, rows padded by `padding` bytes."""
    bytes_per_pixel = RAW_ENCODINGS[encoding][0]
    step = width * bytes_per_pixel + padding
    rows = np.random.default_rng(width * height).integers(0, 256, (height, step), dtype=np.uint8)
    if encoding == "32FC1":  # a depth image's floats, NaN where nothing was measured
        depth = np.full((height, width), np.nan, dtype="<f4")
        depth[:, ::2] = 1.5
        rows[:, : width * 4] = depth.view(np.uint8)
    data = rows
    return RawImage(width=width, height=height, encoding=encoding, step=step, data=data.tobytes())


COLOUR = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8")


@pytest.mark.timeout(300)
def test_every_encoding_size_and_forged_sequence_number(spawn, profile, small_checkpoint) -> None:
    """Every encoding and size the schema allows reaches the agent as a valid frame: depth is
    refused with a count, colour (grey and alpha too) is converted and processed, nothing ends the
    agent or moves the base (no base is alive, so every command must be a stop), and sequence
    numbers that jump backwards or by 2^62 do not turn into billions of skipped frames."""
    sizes = [(1, 1), (3, 2), (2, 3), (224, 224), (640, 480)]
    seqs = iter([5, 2**62, 3, 2**63 - 1, 0, 10**12] * 100)
    with Node("fuzzer", profile=profile, announce=False) as node:
        commands = node.subscribe(Topic.BASE_CMD_VEL, capacity=5000)
        status = node.subscribe(Topic.AGENT_STATUS, capacity=100)
        agent = spawn("agent", "--checkpoint", str(small_checkpoint), ease=True)
        agent.wait_ready(150)
        camera = node.publisher(Topic.CAMERA_COLOR)

        def send(encodings: list[str]) -> AgentStatus:
            for encoding in encodings:
                for width, height in sizes:
                    for padding in (0, 5):
                        frame = _frame_in(encoding, width, height, padding=padding)
                        camera.publish(frame.with_header(Header(seq=next(seqs), stamp_ns=time.time_ns())),
                                       keep_header=True)
                        time.sleep(0.1)  # about the agent's step: the newest-only box keeps most
            time.sleep(1.5)
            reports = [i.message for i in iter(lambda: status.recv(0.5), None)]
            assert agent.process.poll() is None and reports, agent.stderr_text()[-3000:]
            return reports[-1]

        depth = send([e for e in RAW_ENCODINGS if e not in COLOUR])
        assert depth.frames_processed == 0 and depth.interventions.get("frames_refused", 0) >= 5, depth
        assert depth.interventions["frames_refused"] == depth.frames_in, depth
        colour = send(list(COLOUR))
        assert colour.frames_processed >= 10, colour
        assert colour.frames_processed + colour.interventions["frames_refused"] == colour.frames_in, colour
        assert "step_errors" not in colour.interventions, agent.stderr_text()[-3000:]
        assert colour.frames_skipped == 0, colour  # every gap was implausible: restarts, not losses
        assert colour.interventions.get("sequence_restarts", 0) >= colour.frames_in - 2, colour
        received = [i.message for i in iter(lambda: commands.recv(0), None)]
        assert received and all(c.linear_x == 0 and c.angular_z == 0 for c in received)
        assert "Traceback" not in agent.stderr_text() and "frame refused" in agent.stderr_text()
