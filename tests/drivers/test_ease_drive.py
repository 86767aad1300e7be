"""`ease drive` with an emulated-robot config: the full driver set, every agent-facing topic live."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from drive_configs import emulated_config
from waiting import publish_for, wait_for

from firmware_bridge.bus.messages import VelocityCommand
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic
from sim_twin.firmware.virtual_kobuki import VirtualKobuki, VirtualKobukiConfig

pytestmark = pytest.mark.integration
EASE = str(Path(sys.executable).parent / "ease")
LIVE_TOPICS = [Topic.CAMERA_COLOR, Topic.CAMERA_STATUS, Topic.BASE_ODOMETRY, Topic.BASE_SENSORS,
               Topic.BASE_STATUS, Topic.ARM_JOINT_STATES, Topic.ARM_STATUS]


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
        if b"drivers.locobot.run" in argv and name.encode() in argv and str(config).encode() in argv:
            return int(entry.name)
    return None


@pytest.mark.timeout(240)
def test_a_killed_base_driver_is_stopped_at_the_device_and_restarted(tmp_path: Path, bus_port,
                                                                      profile) -> None:
    """The Kobuki keeps its last command: before the supervisor's failsafe, a base driver killed
    with SIGKILL at 0.3 m/s left the base driving (the watchdog died with the driver)."""
    with VirtualKobuki(VirtualKobukiConfig(link=tmp_path / "kobuki")) as kobuki:
        config = tmp_path / "base.toml"
        config.write_text(f'[base]\ntype = "kobuki"\nport = "{kobuki.path}"\nreconnect_period_s = 0.5\n')
        drive = subprocess.Popen([EASE, "drive", "--config", str(config), "--quiet"], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True, env=os.environ.copy())
        done = threading.Event()
        try:
            with Node("test_agent", profile=profile) as node:
                commands = node.publisher(Topic.BASE_CMD_VEL)

                def keep_commanding() -> None:  # as an agent does, through all that follows
                    while not done.wait(0.05):
                        commands.publish(VelocityCommand(linear_x=0.3, angular_z=0.0, source="test"))

                threading.Thread(target=keep_commanding, daemon=True).start()
                assert wait_for(lambda: kobuki.state.base_control.speed > 0, 60)
                first = driver_pid(config, "base")
                assert first is not None
                os.kill(first, signal.SIGKILL)
                killed = time.monotonic()
                assert wait_for(lambda: kobuki.state.base_control.speed == 0, 2.0, poll=0.001)
                stopped_after = time.monotonic() - killed
                # Restarted, it obeys the commands that kept coming.
                assert wait_for(lambda: kobuki.state.base_control.speed > 0, 30)
                assert driver_pid(config, "base") not in (None, first)
        finally:
            done.set()
            drive.send_signal(signal.SIGINT)
            try:
                drive.wait(60)
            except subprocess.TimeoutExpired:
                drive.kill()
        out, err = drive.communicate()
    print(f"stopped {1000 * stopped_after:.0f} ms after SIGKILL")
    assert drive.returncode == 0, err
    assert "base stopped (exit -9)" in err and "zero Base Control sent" in err, err
    assert "base restarted" in err, err


def test_ease_drive_needs_a_config(bus_port) -> None:
    result = subprocess.run([EASE, "drive"], capture_output=True, text=True, timeout=30)
    assert result.returncode == 2 and "--config FILE is needed" in result.stderr


def test_ease_drive_explains_a_bad_config(tmp_path: Path, bus_port) -> None:
    config = tmp_path / "bad.toml"
    config.write_text('[base]\ntype = "roomba"\n')
    result = subprocess.run([EASE, "drive", "--config", str(config)], capture_output=True, text=True,
                            timeout=30)
    assert result.returncode == 2 and "type must be 'kobuki' or 'canopen'" in result.stderr
