"""The agent as a process against the twin as a process, over real Zenoh on loopback."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rrd import printed, verified
from waiting import collect, publish_for, wait_for

from firmware_bridge.bus.messages import AgentState, EmergencyStop
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic
from firmware_bridge.record.mcap_file import is_finished


def drain(subscription) -> None:  # type: ignore[no-untyped-def]
    while subscription.recv(timeout=0) is not None:
        pass


def newest(subscription, seconds: float):  # type: ignore[no-untyped-def]
    """Every message that arrives within `seconds`."""
    return collect(subscription, seconds)


@pytest.mark.timeout(240)
def test_the_agent_drives_from_frames_and_stops_when_they_stop(spawn, profile, small_checkpoint,
                                                                tmp_path: Path) -> None:
    with Node("test_watcher", profile=profile, announce=False) as node:
        commands = node.subscribe(Topic.BASE_CMD_VEL, capacity=1000)
        status = node.subscribe(Topic.AGENT_STATUS, capacity=100)
        twin = spawn("twin", "--scenario", "room", "--seed", "3", ease=True)
        agent = spawn("agent", "--checkpoint", str(small_checkpoint), "--rerun", str(tmp_path / "a.rrd"),
                      "--stale-frame-s", "0.5", "--json", ease=True)
        agent.wait_ready(120)
        processed = []
        assert wait_for(lambda: bool(processed.extend(
            m for m in newest(status, 0.5) if m.frames_processed >= 10) or processed), timeout=120), \
            agent.stderr_text()[-2000:]
        running = processed[-1]
        assert running.state == AgentState.RUNNING and running.frames_in >= running.frames_processed
        # The twin's frames come with their depth, which the focus steering takes (a frame whose
        # depth was late goes on without it, counted).
        assert "depth_frames_refused" not in running.interventions, running
        assert running.interventions.get("frames_without_depth", 0) <= running.frames_processed // 2, running
        assert running.latency_p50_ms > 0 and running.action
        moving = newest(commands, 2.0)
        assert moving and any(m.linear_x != 0 or m.angular_z != 0 for m in moving)
        assert all(m.source == "ease_agent" for m in moving)

        # The emergency stop on the bus: every command is a stop while it is engaged.
        estop = node.publisher(Topic.SAFETY_ESTOP)
        publish_for(estop, EmergencyStop(engaged=True, source="test"), 1.0)
        drain(commands)  # what was already decided before the stop arrived
        held = newest(commands, 1.5)
        assert held and all(m.linear_x == 0 and m.angular_z == 0 for m in held)
        release = node.publisher(Topic.SAFETY_ESTOP_RELEASE)
        publish_for(release, EmergencyStop(engaged=False, source="test"), 0.3)

        # Stop the twin: no frames and no base. The agent commands stops and says why.
        twin.terminate()
        time.sleep(1.5)
        drain(commands)
        after = newest(commands, 1.0)
        assert after and all(m.linear_x == 0 and m.angular_z == 0 for m in after)
        holding = [m for m in newest(status, 2.5) if m.state == AgentState.HOLDING]
        assert holding and "stale_frames" in holding[-1].reason
        assert holding[-1].interventions["estop"] > 0 and holding[-1].interventions["stale_frames"] > 0

        # A clean shutdown ends with a stop and a final status.
        assert agent.terminate(30) == 0, agent.stderr_text()[-2000:]
    final = json.loads(agent.lines[-1])
    assert final["state"] == "stopped" and final["frames_processed"] >= 10
    assert (tmp_path / "a.rrd").stat().st_size > 1000


@pytest.mark.timeout(300)
def test_ease_sim_runs_an_episode_and_prints_the_summary(spawn, small_checkpoint, tmp_path: Path) -> None:
    sim = spawn("sim", "--duration", "10", "--json", "--checkpoint", str(small_checkpoint), "--out",
                str(tmp_path / "session"), ease=True)
    assert sim.process.wait(timeout=280) == 0, sim.stderr_text()[-3000:]
    summary = json.loads(sim.lines[-1])
    assert summary["frames"] > 0 and summary["fps"] > 0
    # Every frame the agent processed was scored, bar two: the first (its truth is stamped just
    # before the agent's first command, which opens the scored window) and the newest frame that
    # arrived during that first, slow step (stamped before the command too, processed after it).
    # The ground truth is a stream that drops under congestion (CI lost one in 300): 1 % slack.
    assert summary["camera_frames"] >= summary["frames"] - 2 - summary["frames"] // 100
    assert set(summary["latency_ms"]) == {"p50", "p99"} and summary["latency_ms"]["p99"] >= \
        summary["latency_ms"]["p50"] > 0
    assert set(summary["events"]) == {"predicted", "ground_truth", "f1_relaxed"}
    assert summary["events"]["ground_truth"] >= 1  # the person changes action within 10 s
    assert 0 <= summary["events"]["f1_relaxed"] <= 1 and summary["keyframes"] >= 0
    assert set(summary["tracking"]) >= {"AR", "AL", "in_view"} and summary["tracking"]["AL"] > 0
    rrd = Path(summary["files"]["rrd"])
    assert verified(rrd)  # the review file loads in Rerun
    text = printed(rrd)
    for entity in ("curves/L_E", "curves/H_t", "camera/attention", "camera/focus", "cell_error"):
        assert entity in text, entity
    assert "camera/image" not in text  # privacy is the agent's default: no raw frame in the review log
    # The session's recording: finished, the agent's output and the ground truth in it, no raw frame.
    mcap = Path(summary["files"]["mcap"])
    assert is_finished(mcap)
    with mcap.open("rb") as f:
        counts = Counter(c.metadata["topic"] for _, c, _ in make_reader(f).iter_messages())
    assert counts["sim/ground_truth"] >= summary["camera_frames"] and counts["agent/status"] >= 1
    assert counts["base/cmd_vel"] >= summary["frames"] and "camera/color" not in counts
    # `ease eval` scores the recording as the live run was scored: the agent's output is the same,
    # and both count the camera frames stamped from the agent's first command to its last, however
    # long its shut-down takes (its Rerun file closing took seconds under CI's load: the live count
    # used to run on to 255 frames against 190 recorded). A few frames of slack for the recorder's
    # start, which may trail the agent's first command.
    scored = spawn("eval", "--recording", str(mcap), "--json", ease=True)
    assert scored.process.wait(120) == 0, scored.stderr_text()
    replayed = json.loads(scored.lines[-1])
    assert replayed["frames"] == summary["frames"] and replayed["keyframes"] == summary["keyframes"]
    assert replayed["events"]["predicted"] == summary["events"]["predicted"]
    assert summary["frames"] - 5 <= replayed["camera_frames"] <= summary["camera_frames"], \
        (summary["frames"], replayed["camera_frames"], summary["camera_frames"])



@pytest.mark.timeout(200)
def test_ease_sim_without_recording_runs_the_twin_and_the_agent_only(spawn, small_checkpoint,
                                                                     tmp_path: Path) -> None:
    out = tmp_path / "bare"
    sim = spawn("sim", "--duration", "5", "--json", "--no-record", "--checkpoint", str(small_checkpoint),
                "--out", str(out), "--steer", "focus", ease=True)
    assert sim.process.wait(timeout=180) == 0, sim.stderr_text()[-3000:]
    summary = json.loads(sim.lines[-1])
    assert summary["frames"] > 0 and summary["files"] == {"rrd": None, "mcap": None}
    assert "steering by its focus point" in sim.stderr_text(), sim.stderr_text()[-2000:]
    assert not any(out.iterdir())  # no recording, no Rerun log
    # Neither the twin's nor any other child's pybullet banner reaches the user.
    assert "pybullet build time" not in sim.stderr_text() + "\n".join(sim.lines)


def _child_pid(parent: int, pattern: str) -> int | None:
    found = subprocess.run(["pgrep", "-P", str(parent), "-f", pattern], capture_output=True, text=True)
    return int(found.stdout.split()[0]) if found.stdout.split() else None


@pytest.mark.timeout(240)
def test_ease_sim_with_a_killed_agent_names_it_and_prints_the_partial_summary(spawn, small_checkpoint,
                                                                             tmp_path: Path) -> None:
    sim = spawn("sim", "--duration", "60", "--json", "--no-record", "--checkpoint", str(small_checkpoint),
                "--out", str(tmp_path / "s"), ease=True)
    assert wait_for(lambda: "twin and agent running" in sim.stderr_text(), 180), sim.stderr_text()[-3000:]
    time.sleep(4.0)  # a few of the agent's statuses (one a second) are on the bus
    agent, twin = (_child_pid(sim.process.pid, f"ease_cli.main {name}") for name in ("agent", "twin"))
    assert agent is not None and twin is not None
    os.kill(agent, signal.SIGKILL)
    assert sim.process.wait(timeout=60) == 1, sim.stderr_text()[-3000:]
    summary = json.loads(sim.lines[-1])
    assert "the agent died (killed by SIGKILL)" in summary["ended_early"]
    assert summary["frames"] > 0 and summary["camera_frames"] > 0 and summary["tracking"]["AL"] > 0
    assert "the agent died (killed by SIGKILL)" in sim.stderr_text() and "Traceback" not in sim.stderr_text()
    assert not Path(f"/proc/{twin}").exists()  # the twin was stopped (and reaped) with it
