"""`ease twin` as its own process: the drivers' topics, at their rates, and commands obeyed."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from waiting import collect, publish_for, wait_for

from firmware_bridge.bus.messages import (
    BaseSensors,
    GroundTruth,
    JointCommand,
    JointStates,
    Odometry,
    PanTiltCommand,
    RawImage,
    VelocityCommand,
)
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

pytestmark = pytest.mark.integration
RATES = {Topic.CAMERA_COLOR: (30, RawImage), Topic.SIM_GROUND_TRUTH: (30, GroundTruth),
         Topic.BASE_ODOMETRY: (50, Odometry), Topic.BASE_SENSORS: (50, BaseSensors),
         Topic.ARM_JOINT_STATES: (100, JointStates)}


def count_for(subscriptions: dict, seconds: float) -> dict:
    counts = dict.fromkeys(subscriptions, 0)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        for topic, subscription in subscriptions.items():
            while (item := subscription.recv(timeout=0)) is not None:
                assert isinstance(item.message, RATES[topic][1])
                counts[topic] += 1
        time.sleep(0.01)
    return counts


def test_the_twin_publishes_the_driver_topics_at_their_rates(spawn, profile) -> None:
    twin = spawn("twin", "--scenario", "urban", "--duration", "60", ease=True)
    with Node("agent_stand_in", profile=profile) as node:
        subscriptions = {t: node.subscribe(t, capacity=1024) for t in RATES}
        assert subscriptions[Topic.CAMERA_COLOR].recv(timeout=60) is not None, twin.stderr_text()
        counts = count_for(subscriptions, 3.0)
    for topic, (rate, _) in RATES.items():
        assert counts[topic] / 3.0 > 0.5 * rate, (topic, counts[topic])  # generous: a shared machine


def test_the_twin_obeys_velocity_and_joint_commands_with_the_drivers_rules(spawn, profile) -> None:
    spawn("twin", "--duration", "60", ease=True)
    with Node("agent_stand_in", profile=profile) as node:
        odometry = node.subscribe(Topic.BASE_ODOMETRY, newest_only=True)
        joints = node.subscribe(Topic.ARM_JOINT_STATES, newest_only=True)
        status = node.subscribe(Topic.ARM_STATUS, newest_only=True)
        assert odometry.recv(timeout=60) is not None
        commands = node.publisher(Topic.BASE_CMD_VEL)
        publish_for(commands, VelocityCommand(linear_x=0.2, angular_z=0.0), 2.0)
        moving = odometry.recv(timeout=2).message
        assert moving.x > 0.15 and moving.linear_x > 0.1
        time.sleep(1.2)  # silence: the watchdog stops the twin's base as it would the robot's
        assert abs(odometry.recv(timeout=2).message.linear_x) < 0.02
        arm = node.publisher(Topic.ARM_JOINT_COMMAND)
        arm.publish(JointCommand(names=("waist",), positions=(0.6,)))
        arm.publish(JointCommand(names=("elbow",), positions=(3.0,)))  # beyond its limit: refused

        def waist() -> float:
            item = joints.recv(timeout=2)
            return dict(zip(item.message.names, item.message.positions, strict=True))["waist"]

        assert wait_for(lambda: abs(waist() - 0.6) < 0.05, 10)
        assert wait_for(lambda: (s := status.recv(timeout=2)) is not None
                        and s.message.counters["rejected_commands"] == 1, 10)


def test_lockstep_advances_only_when_commanded(spawn, profile) -> None:
    spawn("twin", "--lockstep", "--duration", "60", ease=True)
    with Node("trainer", profile=profile) as node:
        frames = node.subscribe(Topic.CAMERA_COLOR, capacity=64)
        commands = node.publisher(Topic.BASE_CMD_VEL)
        first = frames.recv(timeout=60)
        assert first is not None
        time.sleep(1.0)
        assert frames.recv(timeout=0) is None  # no command, no new frame
        seqs, stamps = [], [first.message.header.stamp_ns]
        for _ in range(5):
            commands.publish(VelocityCommand(linear_x=0.0, angular_z=0.0))
            item = frames.recv(timeout=10)
            assert item is not None
            seqs.append(item.message.header.seq)
            stamps.append(item.message.header.stamp_ns)
        assert seqs == list(range(first.message.header.seq + 1, first.message.header.seq + 6))
        # Stamps are simulated time: exactly one frame apart, however long the agent took.
        steps_ms = [(b - a) / 1e6 for a, b in zip(stamps, stamps[1:], strict=False)]
        assert all(abs(step - 1000 / 30) < 5 for step in steps_ms), steps_ms


def test_held_people_wait_for_the_first_velocity_command(spawn, profile) -> None:
    """`--hold-people` (what `ease sim` runs): a person whose script is all walking stands still
    while nothing commands the base, its first action starting "now" on every frame; the first
    command starts the script, and from then its start is fixed."""
    spawn("twin", "--hold-people", "--target-actions", "walk", "--duration", "120", ease=True)
    with Node("agent_stand_in", profile=profile) as node:
        truths = node.subscribe(Topic.SIM_GROUND_TRUTH, capacity=1024)
        assert truths.recv(timeout=60) is not None
        held = collect(truths, 2.0)
        assert len(held) > 10
        assert {(t.target.x, t.target.y) for t in held} == {(held[0].target.x, held[0].target.y)}
        assert {t.action_index for t in held} == {0}
        assert held[-1].action_start_ns - held[0].action_start_ns > 1e9  # the script waits
        publish_for(node.publisher(Topic.BASE_CMD_VEL), VelocityCommand(linear_x=0.0, angular_z=0.0), 2.0)
        walking = collect(truths, 1.0)
    assert walking
    walked = math.hypot(walking[-1].target.x - held[0].target.x, walking[-1].target.y - held[0].target.y)
    assert walked > 0.2, walked
    starts = {t.action_start_ns for t in walking if t.action_index == 0}
    assert len(starts) <= 1 and all(start > held[-1].action_start_ns for start in starts)


def test_bad_twin_options_are_explained(spawn) -> None:
    bad = spawn("twin", "--scenario", "moon", ease=True)
    assert bad.process.wait(60) == 2 and "unknown scenario 'moon'" in bad.stderr_text()
    both = spawn("twin", "--devices", "--lockstep", ease=True)
    assert both.process.wait(60) == 2 and "cannot go with --devices" in both.stderr_text()
    held = spawn("twin", "--hold-people", "--lockstep", ease=True)
    assert held.process.wait(60) == 2 and "--hold-people is for real time" in held.stderr_text()


def test_device_mode_lets_the_real_drivers_move_the_simulated_robot(spawn, start_driver, profile,
                                                                     tmp_path) -> None:
    kobuki, dynamixel = tmp_path / "dev" / "kobuki", tmp_path / "dev" / "ttyDXL"
    twin = spawn("twin", "--devices", "--kobuki-link", str(kobuki), "--dynamixel-link", str(dynamixel),
                 "--duration", "120", ease=True)
    with Node("operator", profile=profile) as node:
        truth = node.subscribe(Topic.SIM_GROUND_TRUTH, newest_only=True)
        assert truth.recv(timeout=60) is not None, twin.stderr_text()
        config = tmp_path / "drive.toml"
        config.write_text(f'[base]\nport = "{kobuki}"\n[arm]\nport = "{dynamixel}"\n'
                          'latency_timer_ms = 16.0\n')  # as configs/twin_devices.toml
        start_driver("base", config)
        start_driver("arm", config)
        odometry = node.subscribe(Topic.BASE_ODOMETRY, newest_only=True)
        joints = node.subscribe(Topic.ARM_JOINT_STATES, newest_only=True)
        assert odometry.recv(timeout=60) is not None and joints.recv(timeout=60) is not None
        commands = node.publisher(Topic.BASE_CMD_VEL)
        publish_for(commands, VelocityCommand(linear_x=0.2, angular_z=0.0), 3.0)
        robot = truth.recv(timeout=2).message.robot
        assert robot.x > 0.2 and abs(robot.y) < 0.05  # the simulated robot drove forward
        assert odometry.recv(timeout=2).message.x == pytest.approx(robot.x, abs=0.1)
        node.publisher(Topic.PAN_TILT_COMMAND).publish(PanTiltCommand(pan=0.5, tilt=0.0))

        def pan() -> float:
            item = joints.recv(timeout=2)
            return dict(zip(item.message.names, item.message.positions, strict=True))["pan"]

        assert wait_for(lambda: abs(pan() - 0.5) < 0.05, 15)  # the simulated head turned


def test_each_frame_comes_with_its_depth_under_the_same_header(spawn, profile) -> None:
    """The depth (16UC1 mm, as the D435 aligns it) of every colour frame, published before it with
    its stamp and seq, reading the person at the distance the twin's truth says."""
    spawn("twin", "--lockstep", "--duration", "60", ease=True)
    with Node("agent_stand_in", profile=profile) as node:
        frames = node.subscribe(Topic.CAMERA_COLOR, capacity=64)
        depths = node.subscribe(Topic.CAMERA_DEPTH, capacity=64)
        truths = node.subscribe(Topic.SIM_GROUND_TRUTH, capacity=64)
        commands = node.publisher(Topic.BASE_CMD_VEL)
        assert frames.recv(timeout=60) is not None
        for _ in range(5):
            commands.publish(VelocityCommand(linear_x=0.0, angular_z=0.0))
            frame = frames.recv(timeout=10)
            assert frame is not None
            depth = depths.recv(timeout=5)  # published first, so usually already there
            while depth is not None and depth.message.header.seq < frame.message.header.seq:
                depth = depths.recv(timeout=5)  # the first frame's, taken before the loop
            assert depth is not None and depth.message.header == frame.message.header
            truth = truths.recv(timeout=10)
            while truth is not None and truth.message.frame_seq < frame.message.header.seq:
                truth = truths.recv(timeout=10)
        metres = depth.message.depth_metres()
        assert depth.message.encoding == "16UC1"
        assert metres.shape == (frame.message.height, frame.message.width)
        assert truth is not None and truth.message.target_box is not None
        left, top, right, bottom = (int(v) for v in truth.message.target_box)
        person = metres[top:bottom, left:right]
        # The person's nearest readings: their front, within half a metre of their distance (what
        # is nearer than the D435's 0.1 m is no reading: a plate of the robot's own, in the twin).
        readings = person[person > 0.1]
        assert abs(float(np.percentile(readings, 5)) - truth.message.target_distance) < 0.5
