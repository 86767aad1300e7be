"""Fuzzing the subscribers that move the robot, in a real process: `ease twin` takes velocity,
joint, pan/tilt and emergency-stop commands through the same intake and safety code as the
drivers. Random bytes, truncated and oversized payloads, other topics' payloads, non-finite
numbers and commands for joints that do not exist are put on its keys over real Zenoh: it must
neither crash nor move, and must count each refusal."""

from __future__ import annotations

import time

import pytest
from fuzz import RawPutter, bad_payload
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from waiting import wait_for

from firmware_bridge.bus.messages import JointCommand, PanTiltCommand, VelocityCommand
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic, spec

pytestmark = pytest.mark.integration
COMMANDS = [Topic.BASE_CMD_VEL, Topic.SAFETY_ESTOP, Topic.SAFETY_ESTOP_RELEASE, Topic.ARM_JOINT_COMMAND,
            Topic.PAN_TILT_COMMAND]
#: Well-formed commands the robot must still refuse: joints it does not have, and a head turned past
#: its limits (the message allows any finite angle; the limits are the driver's).
UNKNOWN_JOINTS = st.lists(st.sampled_from(["elbow_x", "gripper_2", "shoulder ", "WAIST"]), min_size=1,
                          max_size=3).map(lambda names: JointCommand(names=tuple(names),
                                                                     positions=tuple(0.4 for _ in names)))
BEYOND_LIMITS = st.floats(5.0, 100.0).map(lambda angle: PanTiltCommand(pan=angle, tilt=-angle))


def latest(subscription, timeout: float = 2.0):  # type: ignore[no-untyped-def]
    item = subscription.recv(timeout=timeout)
    while item is not None and (newer := subscription.recv(0)) is not None:
        item = newer
    return None if item is None else item.message


@pytest.mark.timeout(300)
def test_bad_commands_never_move_the_twin_and_each_is_counted(spawn, profile) -> None:
    twin = spawn("twin", "--scenario", "room", "--seed", "0", ease=True)
    with Node("fuzzer", profile=profile, announce=False) as node:
        odometry = node.subscribe(Topic.BASE_ODOMETRY, newest_only=True)
        joints = node.subscribe(Topic.ARM_JOINT_STATES, newest_only=True)
        base_status = node.subscribe(Topic.BASE_STATUS, newest_only=True)
        arm_status = node.subscribe(Topic.ARM_STATUS, newest_only=True)
        assert wait_for(lambda: latest(odometry, 0.5) is not None, 90), twin.stderr_text()[-2000:]
        start_pose, start_joints = latest(odometry), latest(joints)
        putter = RawPutter(node, COMMANDS)
        sent = {"refused_by_the_robot": 0}

        @settings(max_examples=6, deadline=None, suppress_health_check=list(HealthCheck))
        @given(malformed=st.lists(bad_payload(COMMANDS), min_size=30, max_size=60),
               well_formed=st.lists(UNKNOWN_JOINTS | BEYOND_LIMITS, min_size=3, max_size=8))
        def put_all(malformed: list[tuple[Topic, bytes]], well_formed: list) -> None:  # type: ignore[type-arg]
            putter.put_refused(malformed, pause_s=0.005)  # within the subscriptions' queues: all taken
            for command in well_formed:
                is_joint = isinstance(command, JointCommand)
                topic = Topic.ARM_JOINT_COMMAND if is_joint else Topic.PAN_TILT_COMMAND
                putter.put(topic, spec(topic).encode(command))
                sent["refused_by_the_robot"] += 1

        put_all()
        time.sleep(2.0)  # let the twin take them all and publish its status
        assert twin.process.poll() is None, twin.stderr_text()[-2000:]
        pose, now_joints = latest(odometry), latest(joints)
        assert abs(pose.x - start_pose.x) < 0.005 and abs(pose.y - start_pose.y) < 0.005
        assert abs(pose.theta - start_pose.theta) < 0.01
        moved = [abs(a - b) for a, b in zip(now_joints.positions, start_joints.positions, strict=True)]
        assert max(moved) < 0.01, dict(zip(now_joints.names, moved, strict=True))
        def counted() -> bool:
            nonlocal base, arm
            base, arm = latest(base_status, 1.5), latest(arm_status, 1.5)
            return base is not None and arm is not None and putter.malformed.total() == \
                base.counters["rejected_commands"] + arm.counters["malformed_commands"]

        base = arm = None
        wait_for(counted, 8.0, poll=0.2)  # statuses come once a second
        assert base is not None and arm is not None
        print(f"sent {sent}; base {base.counters['rejected_commands']}, arm {arm.counters}")
        # Every payload was refused and counted: the base's intake its malformed ones, the arm its
        # malformed ones and the well-formed but impossible ones apart.
        malformed = base.counters["rejected_commands"] + arm.counters["malformed_commands"]
        assert base.counters["rejected_commands"] > 0 and arm.counters["malformed_commands"] > 0
        assert malformed == putter.malformed.total()
        assert arm.counters["rejected_commands"] == sent["refused_by_the_robot"]
        assert not base.estop_latched  # a malformed e-stop neither engaged nor released anything
        # The same twin obeys a good command after all that (so "did not move" above meant refused).
        commands = node.publisher(Topic.BASE_CMD_VEL)
        for _ in range(20):
            commands.publish(VelocityCommand(linear_x=0.0, angular_z=0.5, source="test"))
            time.sleep(0.05)
        assert abs(latest(odometry).theta - pose.theta) > 0.05
    assert "Traceback" not in twin.stderr_text()
