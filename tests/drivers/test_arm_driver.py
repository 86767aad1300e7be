"""The arm and pan/tilt driver as its own process, against the virtual Dynamixel bus."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
from drive_configs import arm_config
from waiting import wait_for

from emulators.virtual_dynamixel import LOCOBOT_WX250S_SERVOS, Fault, VirtualDynamixelBus
from firmware_bridge.bus.messages import JointCommand, PanTiltCommand
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic
from firmware_bridge.protocols.dynamixel.control_table import radians_to_ticks
from robot_core.description import LOCOBOT_WX250S, bus_watchdog_units

pytestmark = pytest.mark.integration


@pytest.fixture
def servos(tmp_path: Path):
    with VirtualDynamixelBus(LOCOBOT_WX250S_SERVOS, link=tmp_path / "ttyDXL") as bus:
        yield bus


@pytest.fixture
def arm(servos, start_driver, tmp_path: Path, profile):
    driver = start_driver("arm", arm_config(tmp_path, servos.path))
    with Node("test_arm_user", profile=profile) as node:
        states = node.subscribe(Topic.ARM_JOINT_STATES, newest_only=True)
        assert states.recv(timeout=30) is not None, driver.stderr_text()
        yield node, states, driver


def latest_positions(states) -> dict[str, float]:
    item = states.recv(timeout=2)
    assert item is not None
    return dict(zip(item.message.names, item.message.positions, strict=True))


def test_joint_states_name_every_joint_and_the_servos_are_set_up(arm, servos) -> None:
    node, states, _ = arm
    item = states.recv(timeout=2)
    assert item.message.names == LOCOBOT_WX250S.names
    assert len(item.message.velocities) == len(item.message.efforts) == 9
    assert all(s.get("torque_enable") == 1 for s in servos.servos)  # shadows follow their masters
    assert servos.servo(2).get("drive_mode") & 0x04 and not servos.servo(10).get("drive_mode") & 0x04
    status = node.subscribe(Topic.ARM_STATUS, newest_only=True).recv(timeout=5)
    assert status is not None and status.message.rate_hz > 30 and not status.message.faults


def test_a_joint_command_moves_the_joints(arm, servos) -> None:
    node, states, _ = arm
    node.publisher(Topic.ARM_JOINT_COMMAND).publish(
        JointCommand(names=("waist", "elbow"), positions=(0.5, 0.3), duration=0.5))
    assert wait_for(lambda: abs(latest_positions(states)["waist"] - 0.5) < 0.01, 10)
    assert latest_positions(states)["elbow"] == pytest.approx(0.3, abs=0.01)
    assert servos.servo(5).get("goal_position") == radians_to_ticks(0.3)  # the shadow followed


def test_every_move_is_profiled_duration_zero_and_none_mean_the_default(arm, servos) -> None:
    """A profile velocity of 0 is "unlimited" to an X-series servo: a command with duration 0
    once made the waist jump 1 rad within one 20-ms sample, and every later move stayed instant."""
    from drivers.locobot.arm import ARM_PROFILE_MS, MIN_PROFILE_MS

    node, states, _ = arm
    commands = node.publisher(Topic.ARM_JOINT_COMMAND)
    waist = servos.servo(1)
    for goal, duration in ((1.0, 0.0), (0.0, None), (-0.5, 0.05)):
        commands.publish(JointCommand(names=("waist",), positions=(goal,), duration=duration))
        assert wait_for(lambda g=goal: waist.get("goal_position") == radians_to_ticks(g), 5)
        expected = ARM_PROFILE_MS if not duration else MIN_PROFILE_MS
        assert waist.get("profile_velocity") == expected, (duration, waist.get("profile_velocity"))
        start = latest_positions(states)["waist"]
        time.sleep(0.2)  # a tenth of the default profile: far from the goal yet
        assert abs(latest_positions(states)["waist"] - goal) > 0.3 * abs(goal - start), (goal, duration)
        assert wait_for(lambda g=goal: abs(latest_positions(states)["waist"] - g) < 0.02, 10)


def test_the_servos_bus_watchdog_is_armed_and_the_cyclic_reads_keep_it_fed(arm, servos) -> None:
    """Armed on every servo, shadows included (they follow their masters), and never running out
    while the driver lives."""
    time.sleep(1.0)
    armed = bus_watchdog_units(LOCOBOT_WX250S, 100.0)
    assert armed == 15  # 300 ms in the servo's 20-ms units
    assert {s.id: s.get("bus_watchdog") for s in servos.servos} == {s.id: armed for s in servos.servos}
    assert all(s.watchdog_expired_at is None for s in servos.servos)


def test_a_stalled_driver_finds_its_servos_stopped_re_arms_them_and_moves_on_a_fresh_command(
        arm, servos) -> None:
    """A driver stopped for 0.3 s (SIGSTOP: a real stall) misses the watchdog: the servos stop
    where they are and refuse goals. On waking it sees the gap, re-arms them, says so in its
    status, and the next command moves the arm."""
    node, _, driver = arm
    waist = servos.servo(1)
    commands = node.publisher(Topic.ARM_JOINT_COMMAND)
    commands.publish(JointCommand(names=("waist",), positions=(2.0,), duration=6.0))
    assert wait_for(lambda: waist.body.sample(time.monotonic())[1] != 0, 10)
    os.kill(driver.process.pid, signal.SIGSTOP)
    try:
        assert wait_for(lambda: waist.get("bus_watchdog") == -1, 1.0)
        time.sleep(0.2)
    finally:
        os.kill(driver.process.pid, signal.SIGCONT)
    frozen = waist.body.sample(time.monotonic())[0]
    assert frozen < radians_to_ticks(1.0)  # stopped early in its 6-s move, and it stays stopped
    status = node.subscribe(Topic.ARM_STATUS, newest_only=True)
    assert wait_for(lambda: (s := status.recv(timeout=2)) is not None
                    and s.message.counters["bus_watchdog_expiries"] == 1
                    and any("bus watchdog stopped them" in f for f in s.message.faults), 10)
    assert waist.get("bus_watchdog") == bus_watchdog_units(LOCOBOT_WX250S, 100.0)
    assert waist.body.sample(time.monotonic())[0] == frozen
    commands.publish(JointCommand(names=("waist",), positions=(0.3,), duration=0.6))
    assert wait_for(lambda: waist.body.sample(time.monotonic())[0] == radians_to_ticks(0.3), 10)
    assert wait_for(lambda: (s := status.recv(timeout=2)) is not None and not s.message.faults, 5)


def test_an_out_of_limit_command_moves_nothing_and_says_why(arm, servos) -> None:
    node, states, _ = arm
    before = latest_positions(states)
    status = node.subscribe(Topic.ARM_STATUS, newest_only=True)
    node.publisher(Topic.ARM_JOINT_COMMAND).publish(
        JointCommand(names=("waist", "elbow"), positions=(0.5, 2.5)))
    assert wait_for(lambda: (s := status.recv(timeout=2)) is not None
                    and s.message.counters["rejected_commands"] == 1, 10)
    time.sleep(0.5)
    assert latest_positions(states) == pytest.approx(before, abs=1e-3)
    assert servos.servo(1).get("goal_position") == 2048
    detail = status.recv(timeout=3).message.detail
    assert "elbow = 2.500 rad" in detail and "1.606" in detail


def test_pan_tilt_commands_move_the_head(arm) -> None:
    node, states, _ = arm
    node.publisher(Topic.PAN_TILT_COMMAND).publish(PanTiltCommand(pan=0.4, tilt=-0.3))
    assert wait_for(lambda: abs(latest_positions(states)["pan"] - 0.4) < 0.01, 10)
    assert latest_positions(states)["tilt"] == pytest.approx(-0.3, abs=0.01)


def test_a_hardware_error_is_published_as_a_fault(arm, servos) -> None:
    node, _, _ = arm
    servos.servo(7).inject(Fault.HARDWARE_ERROR)
    status = node.subscribe(Topic.ARM_STATUS, newest_only=True)
    assert wait_for(lambda: (s := status.recv(timeout=2)) is not None
                    and any("wrist_angle" in f and "overload" in f for f in s.message.faults), 10)


def test_shutdown_goes_to_the_sleep_pose_and_torque_off(arm, servos) -> None:
    _, _, driver = arm
    code = driver.terminate(timeout=20)
    # -9: it was still running 20 s after SIGTERM (killed); its log says how far its stop got.
    assert code == 0, f"the arm driver ended with {code}; its stderr:\n{driver.stderr_text()[-6000:]}"
    assert servos.servo(2).get("goal_position") == radians_to_ticks(-1.1)
    assert all(s.get("torque_enable") == 0 for s in servos.servos)


def test_a_missing_servo_at_start_fails_with_its_id(tmp_path: Path, start_driver) -> None:
    without_wrist = tuple(s for s in LOCOBOT_WX250S_SERVOS if s.id != 7)
    with VirtualDynamixelBus(without_wrist, link=tmp_path / "ttyDXL") as bus:
        driver = start_driver("arm", arm_config(tmp_path, bus.path))
        assert driver.process.wait(60) == 3
        assert "servos missing" in driver.stderr_text() and "7 (wrist_angle)" in driver.stderr_text()


def test_fuzzed_joint_and_pan_tilt_payloads_move_nothing_and_each_is_counted(arm, servos) -> None:
    """Random bytes, cut and oversized payloads, other topics' payloads and non-finite numbers on
    the arm's two command keys, from a raw Zenoh publisher: the driver keeps running, no servo
    moves, and its status counts every one of them as malformed."""
    from fuzz import RawPutter, put_bad_payloads

    node, states, driver = arm
    status = node.subscribe(Topic.ARM_STATUS, newest_only=True)
    before = latest_positions(states)
    keys = [Topic.ARM_JOINT_COMMAND, Topic.PAN_TILT_COMMAND]
    putter = RawPutter(node, keys)
    put_bad_payloads(putter, keys, examples=5, min_size=20, max_size=40, pause_s=0.005)
    counted = wait_for(lambda: (item := status.recv(timeout=1.5)) is not None
                       and item.message.counters["malformed_commands"] == putter.malformed.total(), 10)
    assert counted, driver.stderr_text()[-2000:]
    after = latest_positions(states)
    assert max(abs(after[name] - before[name]) for name in before) < 0.01
    assert driver.process.poll() is None and "Traceback" not in driver.stderr_text()
