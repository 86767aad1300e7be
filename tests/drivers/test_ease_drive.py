"""`ease drive` with an emulated-robot config: the full driver set, every agent-facing topic live."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest
from drive_configs import arm_config, canopen_config, emulated_config, kobuki_config
from waiting import publish_for, wait_for

from emulators.virtual_dynamixel import LOCOBOT_WX250S_SERVOS, VirtualDynamixelBus
from emulators.virtual_kobuki import VirtualKobuki, VirtualKobukiConfig
from firmware_bridge.bus.messages import JointCommand, VelocityCommand
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic
from firmware_bridge.protocols.dynamixel.control_table import radians_to_ticks

pytestmark = pytest.mark.integration
EASE = str(Path(sys.executable).parent / "ease")
LIVE_TOPICS = [Topic.CAMERA_COLOR, Topic.CAMERA_STATUS, Topic.BASE_ODOMETRY, Topic.BASE_SENSORS,
               Topic.BASE_STATUS, Topic.ARM_JOINT_STATES, Topic.ARM_STATUS]
AT_0_3_M_S = VelocityCommand(linear_x=0.3, angular_z=0.0, source="test")


def test_ease_drive_runs_the_emulated_robot_and_stops_it_safely(tmp_path: Path, bus_port, profile) -> None:
    drive = subprocess.Popen([EASE, "drive", "--config", str(emulated_config(tmp_path)), "--quiet"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=os.environ.copy())
    try:
        with Node("observer", profile=profile) as node:
            watcher = node.watch_nodes()
            subscriptions = {t: node.subscribe(t, newest_only=True) for t in LIVE_TOPICS}
            for topic, subscription in subscriptions.items():
                assert subscription.recv(timeout=60) is not None, f"{topic} is not live"
            assert watcher.wait_for(lambda alive: {"base_driver", "arm_driver", "camera_driver",
                                                   "emulated_robot"} <= alive, 10)
            commands = node.publisher(Topic.BASE_CMD_VEL)
            odometry = subscriptions[Topic.BASE_ODOMETRY]
            publish_for(commands, VelocityCommand(linear_x=0.2, angular_z=0.0), 2.0)
            assert odometry.recv(timeout=2).message.x > 0.05
            drive.send_signal(signal.SIGINT)
            assert drive.wait(60) == 0
            assert watcher.wait_for(lambda alive: not alive & {"base_driver", "arm_driver",
                                                               "camera_driver", "emulated_robot"}, 10)
    finally:
        if drive.poll() is None:
            drive.kill()
    out, err = drive.communicate()
    assert "started base, arm, camera against the emulated robot" in out
    assert "Traceback" not in err


def driver_pid(config: Path, name: str) -> int | None:
    """The pid of `ease drive`'s child running driver `name` for `config`."""
    for entry in Path("/proc").iterdir():
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        runner = b"drivers.locobot.run" in argv or b"ease_cli.emulated_can" in argv  # the latter: CAN drives
        if runner and name.encode() in argv and str(config).encode() in argv:
            return int(entry.name)
    return None


# -- a driver killed mid-motion: the shared part of each device's test -----------------------

@dataclass
class Supervisor:
    """`ease drive --config CONFIG` as a test's child; `err` once it has ended."""

    process: subprocess.Popen[str]
    err: str = ""


@contextmanager
def supervising(config: Path) -> Iterator[Supervisor]:
    """`ease drive` for the block, then Ctrl-C (every driver stops its device) and its stderr."""
    process = subprocess.Popen([EASE, "drive", "--config", str(config), "--quiet"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=os.environ.copy())
    supervisor = Supervisor(process)
    try:
        yield supervisor
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(60)
        except subprocess.TimeoutExpired:
            process.kill()
        supervisor.err = process.communicate()[1]


@contextmanager
def publishing(publisher, message, period: float = 0.05) -> Iterator[None]:  # type: ignore[no-untyped-def]
    """`message` every `period` s for the block, as an agent keeps a command alive through all
    that happens meanwhile."""
    done = threading.Event()

    def keep_publishing() -> None:
        while not done.wait(period):
            publisher.publish(message)

    thread = threading.Thread(target=keep_publishing, daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join(2)


def kill_mid_motion(config: Path, driver: str, moving: Callable[[], bool],
                    stopped: Callable[[], bool] | None, stop_within_s: float) -> float | None:
    """SIGKILL `driver` once its device is `moving`; the seconds until the device is `stopped`
    (None where nothing outlives the driver to look at), once it has been restarted."""
    assert wait_for(moving, 60), f"the {driver}'s device never moved"
    first = driver_pid(config, driver)
    assert first is not None, f"no {driver} driver process for {config}"
    os.kill(first, signal.SIGKILL)
    killed = time.monotonic()
    stopped_after = None
    if stopped is not None:
        assert wait_for(stopped, stop_within_s, poll=0.001), \
            f"the {driver}'s device still moves {stop_within_s} s after its driver's SIGKILL"
        stopped_after = time.monotonic() - killed
    assert wait_for(lambda: driver_pid(config, driver) not in (None, first), 30), f"{driver} not restarted"
    return stopped_after


def assert_made_safe_and_restarted(supervisor: Supervisor, driver: str, done: str) -> None:
    """`ease drive` said what it did at the device, restarted the driver, and ended cleanly."""
    err = supervisor.err
    assert supervisor.process.returncode == 0, err
    assert f"{driver} stopped (exit -9)" in err and done in err, err
    assert f"{driver} restarted" in err and "Traceback" not in err, err


def send_until(publisher, message, taken: Callable[[], bool], timeout: float = 30.0) -> None:  # type: ignore[no-untyped-def]
    """Publish `message` every 0.2 s until the device has `taken` it (a fresh driver's
    subscription needs a moment to be found)."""
    assert wait_for(lambda: (publisher.publish(message), taken())[1], timeout, poll=0.2), \
        f"{message} was never taken"


@pytest.mark.timeout(240)
def test_a_killed_base_driver_is_stopped_at_the_device_and_restarted(tmp_path: Path, bus_port,
                                                                      profile) -> None:
    """The Kobuki keeps its last command: before the supervisor's failsafe, a base driver killed
    with SIGKILL at 0.3 m/s left the base driving (the watchdog died with the driver)."""
    with VirtualKobuki(VirtualKobukiConfig(link=tmp_path / "kobuki")) as kobuki:
        config = kobuki_config(tmp_path, kobuki.path)

        def speed() -> int:
            return kobuki.state.base_control.speed

        with supervising(config) as supervisor, Node("test_agent", profile=profile) as node, \
                publishing(node.publisher(Topic.BASE_CMD_VEL), AT_0_3_M_S):
            stopped_after = kill_mid_motion(config, "base", lambda: speed() > 0, lambda: speed() == 0, 2.0)
            assert wait_for(lambda: speed() > 0, 30)  # restarted, it obeys the commands that kept coming
    print(f"stopped {1000 * stopped_after:.0f} ms after SIGKILL")
    assert_made_safe_and_restarted(supervisor, "base", "zero Base Control sent")


@pytest.mark.timeout(240)
def test_a_killed_arm_driver_is_stopped_by_the_servos_watchdog_and_restarted(tmp_path: Path, bus_port,
                                                                             profile) -> None:
    """X-series servos hold their last goal: before the Bus Watchdog, an arm driver killed with
    SIGKILL in the middle of a long move left the arm to finish it with nobody watching."""
    with VirtualDynamixelBus(LOCOBOT_WX250S_SERVOS, link=tmp_path / "ttyDXL") as servos:
        config = arm_config(tmp_path, servos.path)
        waist = servos.servo(1)

        def sample() -> tuple[float, float]:  # where the waist is, and its speed (ticks, ticks/s)
            return waist.body.sample(time.monotonic())

        far, home = radians_to_ticks(2.5), radians_to_ticks(0.0)
        with supervising(config) as supervisor, Node("test_arm_user", profile=profile) as node:
            commands = node.publisher(Topic.ARM_JOINT_COMMAND)
            send_until(commands, JointCommand(names=("waist",), positions=(2.5,), duration=8.0),
                       lambda: waist.get("goal_position") == far)
            stopped_after = kill_mid_motion(config, "arm", lambda: sample()[1] != 0,
                                            lambda: sample()[1] == 0, 1.5)
            frozen = sample()[0]
            time.sleep(0.5)
            assert sample()[0] == frozen and abs(far - frozen) > 1000  # held far short of its goal
            # Restarted, it cleared the watchdog's error: a fresh command moves the arm again.
            send_until(commands, JointCommand(names=("waist",), positions=(0.0,), duration=1.0),
                       lambda: waist.get("goal_position") == home)
            assert wait_for(lambda: sample()[0] == home, 10)
    print(f"stopped {1000 * stopped_after:.0f} ms after SIGKILL")
    assert_made_safe_and_restarted(supervisor, "arm", "the servos' bus watchdog stops them 300 ms")


@pytest.mark.timeout(240)
def test_a_killed_canopen_base_driver_gets_a_quick_stop_and_is_restarted(tmp_path: Path, bus_port,
                                                                         profile) -> None:
    """The CiA 402 quick stop from the supervisor. Its emulated drives live inside the base
    driver's process (python-can's virtual channel stays in one) and die with it, so there is no
    drive left to watch here: `test_canopen_base.py` times the quick stop against drives left
    running; this is the supervisor's part, and the restart."""
    config = canopen_config(tmp_path)
    with supervising(config) as supervisor, Node("test_agent", profile=profile) as node, \
            publishing(node.publisher(Topic.BASE_CMD_VEL), AT_0_3_M_S):
        odometry = node.subscribe(Topic.BASE_ODOMETRY, newest_only=True)

        def driving() -> bool:
            item = odometry.recv(timeout=0.5)
            return item is not None and item.message.linear_x > 0.25

        kill_mid_motion(config, "base", driving, None, 0.0)
        while odometry.recv(timeout=0) is not None:  # nothing from before the kill counts
            pass
        assert wait_for(driving, 30)  # restarted, it obeys the commands that kept coming
    assert_made_safe_and_restarted(supervisor, "base", "CiA 402 quick stop sent to wheel drives 1 and 2")
    sent_after = re.search(r"quick stop sent.* (\d+) ms after its exit was seen", supervisor.err)
    assert sent_after is not None, supervisor.err
    print(f"quick stop sent {sent_after.group(1)} ms after the supervisor saw the exit")


def test_ease_drive_needs_a_config(bus_port) -> None:
    result = subprocess.run([EASE, "drive"], capture_output=True, text=True, timeout=30)
    assert result.returncode == 2 and "--config FILE is needed" in result.stderr


def test_ease_drive_explains_a_bad_config(tmp_path: Path, bus_port) -> None:
    config = tmp_path / "bad.toml"
    config.write_text('[base]\ntype = "roomba"\n')
    result = subprocess.run([EASE, "drive", "--config", str(config)], capture_output=True, text=True,
                            timeout=30)
    assert result.returncode == 2 and "type must be 'kobuki' or 'canopen'" in result.stderr
