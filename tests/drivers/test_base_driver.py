"""The Kobuki base driver as its own process, against the virtual Kobuki on a real pty."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from waiting import wait_for

from emulators.virtual_kobuki import VirtualKobuki, VirtualKobukiConfig
from firmware_bridge.bus.messages import EmergencyStop, LinkState, VelocityCommand
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.profiles import open_session
from firmware_bridge.bus.topics import Topic, spec

pytestmark = pytest.mark.integration


@pytest.fixture
def kobuki(tmp_path: Path):
    with VirtualKobuki(VirtualKobukiConfig(link=tmp_path / "kobuki")) as robot:
        yield robot


@pytest.fixture
def base(kobuki, start_driver, tmp_path: Path, profile):
    config = tmp_path / "drive.toml"
    config.write_text(f'[base]\ntype = "kobuki"\nport = "{kobuki.path}"\nreconnect_period_s = 0.5\n')
    driver = start_driver("base", config)
    with Node("test_operator", profile=profile) as node:
        status = node.subscribe(Topic.BASE_STATUS, newest_only=True)
        assert wait_for(lambda: latest_link(status) is LinkState.ALIVE, 20), driver.stderr_text()
        yield Base(node, kobuki, status)


def latest_link(status) -> LinkState | None:
    item = status.recv(timeout=0.2)
    return item.message.link if item else None


class Base:
    def __init__(self, node: Node, robot: VirtualKobuki, status) -> None:
        self.node, self.robot, self.status = node, robot, status
        self.commands = node.publisher(Topic.BASE_CMD_VEL)
        self.estop = node.publisher(Topic.SAFETY_ESTOP)
        self.release = node.publisher(Topic.SAFETY_ESTOP_RELEASE)

    def drive(self, linear: float, angular: float, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.commands.publish(VelocityCommand(linear_x=linear, angular_z=angular, source="test"))
            time.sleep(0.05)

    @property
    def speed(self) -> int:
        return self.robot.state.base_control.speed

    def status_where(self, predicate, timeout: float = 5.0):
        """The first status (they come once a second) for which `predicate` holds."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            item = self.status.recv(timeout=1.5)
            if item is not None and predicate(item.message):
                return item.message
        raise AssertionError("no base status matched")


def test_commanded_velocity_produces_matching_odometry(base: Base) -> None:
    odometry = base.node.subscribe(Topic.BASE_ODOMETRY, newest_only=True)
    base.drive(0.2, 0.0, 2.5)
    item = odometry.recv(timeout=2)
    assert item is not None
    assert item.message.linear_x == pytest.approx(0.2, abs=0.02)
    assert item.message.x == pytest.approx(base.robot.body.x, abs=0.02)
    assert item.message.x > 0.25  # ramped up at 0.3 m/s^2, then 0.2 m/s


def test_watchdog_stops_the_base_after_silence(base: Base) -> None:
    base.drive(0.2, 0.0, 1.5)
    assert base.speed > 0
    silent_from = time.monotonic()
    assert wait_for(lambda: base.speed == 0, 5)
    stopped = next(t for t, c in base.robot.state.base_control_log if t > silent_from and c.speed == 0)
    assert stopped - silent_from > 0.3  # not before the 0.5 s watchdog (less the last command's age)
    base.status_where(lambda s: s.counters["watchdog_stops"] >= 1)


def test_bumper_refuses_forward_but_lets_the_base_back_off(base: Base) -> None:
    base.robot.body.bumper = 0x02
    base.drive(0.2, 0.0, 1.0)
    assert base.speed == 0
    base.drive(-0.1, 0.0, 1.0)
    assert base.speed < 0
    base.status_where(lambda s: any("bumper" in f for f in s.faults))


@pytest.mark.parametrize("hazard", ["cliff", "wheel_drop"])
def test_cliff_or_wheel_drop_stops_and_refuses_until_cleared(base: Base, hazard: str) -> None:
    base.drive(0.2, 0.0, 1.0)
    assert base.speed > 0
    setattr(base.robot.body, hazard, 0x01)
    base.drive(0.2, 0.0, 0.6)
    assert base.speed == 0
    setattr(base.robot.body, hazard, 0)
    time.sleep(0.2)
    assert base.speed == 0  # cleared, but nothing newer than the clearing has come
    base.drive(0.2, 0.0, 1.0)
    assert base.speed > 0


def test_emergency_stop_latches_until_released(base: Base) -> None:
    base.drive(0.2, 0.0, 1.0)
    base.estop.publish(EmergencyStop(engaged=True, source="test", reason="hand on the button"))
    base.drive(0.2, 0.0, 1.0)
    assert base.speed == 0
    base.status_where(lambda s: s.estop_latched and any("hand on the button" in f for f in s.faults))
    base.estop.publish(EmergencyStop(engaged=False, source="test"))  # on the engage topic: refused
    base.release.publish(EmergencyStop(engaged=False, source="ease_agent"))  # not who engaged it
    base.drive(0.2, 0.0, 1.0)
    assert base.speed == 0
    status = base.status_where(lambda s: s.counters.get("estop_releases_refused", 0) >= 2)
    assert status.estop_latched and any("latched by test" in f for f in status.faults)
    base.release.publish(EmergencyStop(engaged=False, source="test"))
    base.drive(0.2, 0.0, 1.0)
    assert base.speed > 0


def test_malformed_commands_are_rejected_counted_and_never_executed(base: Base, profile) -> None:
    raw = open_session(profile)
    try:
        key = spec(Topic.BASE_CMD_VEL).key()
        for payload in (b'{"linear_x": NaN}', b"\xff" * 10,
                        b'{"header":{"stamp_ns":1,"seq":1},"linear_x":1e999,"angular_z":0,"source":""}'):
            for _ in range(5):
                raw.put(key, payload)
                time.sleep(0.05)
    finally:
        raw.close()
    time.sleep(1.2)
    assert base.speed == 0 and base.robot.body.x == 0.0
    base.status_where(lambda s: s.counters["rejected_commands"] >= 10)


def test_unplugging_the_base_reconnects_and_waits_for_a_fresh_command(base: Base) -> None:
    base.drive(0.2, 0.0, 1.0)
    base.robot.pty.unplug()
    assert wait_for(lambda: latest_link(base.status) is LinkState.DISCONNECTED, 10)
    base.robot.pty.replug()
    assert wait_for(lambda: latest_link(base.status) is LinkState.ALIVE, 15)
    time.sleep(0.3)
    assert base.speed == 0
    base.drive(0.2, 0.0, 1.0)
    assert base.speed > 0
    base.status_where(lambda s: s.counters["reconnects"] >= 1)


def test_incompatible_firmware_is_refused_with_a_reason(tmp_path: Path, start_driver) -> None:
    config = VirtualKobukiConfig(link=tmp_path / "kobuki", firmware_version=(2, 0, 0))
    with VirtualKobuki(config) as robot:
        drive = tmp_path / "drive.toml"
        drive.write_text(f'[base]\nport = "{robot.path}"\n')
        driver = start_driver("base", drive)
        assert driver.process.wait(30) == 3
        assert "firmware 2.0.0" in driver.stderr_text() and "needs firmware 1.x" in driver.stderr_text()


def test_a_missing_device_is_reported_and_retried(tmp_path: Path, start_driver, profile) -> None:
    drive = tmp_path / "drive.toml"
    drive.write_text(f'[base]\nport = "{tmp_path / "kobuki"}"\nreconnect_period_s = 0.5\n')
    start_driver("base", drive)
    with Node("watcher", profile=profile) as node:
        status = node.subscribe(Topic.BASE_STATUS, newest_only=True)
        item = status.recv(timeout=20)
        assert item is not None and item.message.link is LinkState.DISCONNECTED
        assert any("does not exist" in f and "udev rule" in f for f in item.message.faults)
        with VirtualKobuki(VirtualKobukiConfig(link=tmp_path / "kobuki")):
            assert wait_for(lambda: latest_link(status) is LinkState.ALIVE, 15)


def test_garbage_on_the_serial_line_is_counted_and_the_packets_after_it_still_drive(base: Base,
                                                                                     profile) -> None:
    """Random bytes, fake headers and cut frames between the firmware's feedback frames: the
    driver keeps running, counts what it skipped, publishes odometry from the good frames, and
    still obeys commands."""
    import random

    rng = random.Random(7)
    odometry = base.node.subscribe(Topic.BASE_ODOMETRY, capacity=1000)
    before = base.status_where(lambda s: "bytes_skipped" in s.counters).counters
    frame = base.robot._feedback_packet(base.robot.body.advance(0.0))
    for _ in range(60):
        noise = rng.choice([bytes(rng.randrange(256) for _ in range(rng.randrange(1, 80))),
                            b"\xaa\x55" + bytes(rng.randrange(256) for _ in range(rng.randrange(0, 20))),
                            frame[:rng.randrange(3, len(frame) - 1)],  # a frame cut short
                            frame[:-1] + bytes([frame[-1] ^ 0xFF])])  # a frame with a bad checksum
        base.robot.inject_noise(noise)
        time.sleep(0.02)
    received = [i for i in iter(lambda: odometry.recv(0), None)]  # what came during the noise
    assert len(received) > 20  # the good frames between the noise still made odometry
    after = base.status_where(lambda s: s.counters["bytes_skipped"] > before["bytes_skipped"]).counters
    assert after["checksum_errors"] > before["checksum_errors"]
    assert after["packets"] > before["packets"]
    base.drive(0.2, 0.0, 1.0)
    assert base.speed > 0  # commands still work after all that


def _ease_estop(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ease_cli.main", "estop", *args], capture_output=True,
                          text=True, timeout=60)


def test_ease_estop_engages_and_only_the_engager_or_the_operator_releases(base: Base) -> None:
    base.drive(0.2, 0.0, 1.0)
    engaged = _ease_estop("engage", "--source", "ease_agent", "--reason", "person too close")
    assert engaged.returncode == 0 and "latched" in engaged.stdout, engaged.stdout + engaged.stderr
    base.drive(0.2, 0.0, 1.0)
    assert base.speed == 0
    refused = _ease_estop("release", "--source", "twin")
    assert refused.returncode == 1 and "was refused" in refused.stdout, refused.stdout + refused.stderr
    base.drive(0.2, 0.0, 1.0)
    assert base.speed == 0
    released = _ease_estop("release")  # the operator's
    assert released.returncode == 0 and "clear" in released.stdout, released.stdout + released.stderr
    base.drive(0.2, 0.0, 1.0)
    assert base.speed > 0
