"""The host side of the Kobuki protocol against the virtual Kobuki over a real pty."""

from __future__ import annotations

import math
import time

import pytest

from drivers.locobot.kobuki_odometry import KobukiOdometry
from emulators.virtual_kobuki import VirtualKobuki, VirtualKobukiConfig
from firmware_bridge.links.serial import LinkLostError, SerialConfig, SerialLink
from firmware_bridge.protocols import kobuki as k


def _collect(link: SerialLink, parser: k.Parser, seconds: float) -> list[list]:
    packets: list[list] = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        packets += parser.feed(link.read(timeout=0.05))
    return packets


@pytest.fixture
def robot(tmp_path):
    with VirtualKobuki(VirtualKobukiConfig(link=tmp_path / "kobuki")) as virtual:
        yield virtual


def test_feedback_streams_at_50_hz_and_extra_requests_are_answered(robot: VirtualKobuki) -> None:
    with SerialLink(SerialConfig(robot.path)) as link:
        parser = k.Parser()
        link.write(k.encode(k.RequestExtra(k.ExtraFlag.HARDWARE_VERSION | k.ExtraFlag.FIRMWARE_VERSION
                                           | k.ExtraFlag.UNIQUE_ID)))
        packets = _collect(link, parser, 1.0)
    items = [item for packet in packets for item in packet]
    basics = [i for i in items if isinstance(i, k.BasicSensorData)]
    assert 35 <= len(basics) <= 60  # about 50 in one second
    stamps = [b.timestamp_ms for b in basics]
    assert {(b - a) & 0xFFFF for a, b in zip(stamps, stamps[1:], strict=False)} <= {20}
    versions = {type(i).__name__: str(i) for i in items
                if isinstance(i, (k.HardwareVersion, k.FirmwareVersion, k.UniqueDeviceId))}
    assert versions == {"HardwareVersion": "1.0.4", "FirmwareVersion": "1.2.0",
                        "UniqueDeviceId": "4b4f4255-4b490001-00c0ffee"}
    assert parser.stats.checksum_errors == 0 and parser.stats.bytes_skipped == 0


def test_odometry_follows_a_commanded_arc(robot: VirtualKobuki) -> None:
    v, w = 0.2, 0.5  # an arc of radius 0.4 m to the left
    command = k.encode(k.BaseControl(*k.velocity_to_speed_radius(v, w)))
    odometry = KobukiOdometry()
    parser = k.Parser()
    with SerialLink(SerialConfig(robot.path)) as link:
        deadline = time.monotonic() + 2.5
        while time.monotonic() < deadline:
            for packet in parser.feed(link.read(timeout=0.05)):
                basic = next((i for i in packet if isinstance(i, k.BasicSensorData)), None)
                inertial = next((i for i in packet if isinstance(i, k.Inertial)), None)
                if basic is not None:
                    odometry.update(basic, inertial.angle_rad if inertial else None)
                    link.write(command)  # after every feedback frame, as the vendor driver does
    pose = odometry.pose
    radius = math.hypot(pose.x, pose.y - 0.4)
    assert radius == pytest.approx(0.4, abs=0.02)  # still on the circle about (0, 0.4)
    assert pose.theta > 0.8  # about 1.2 rad in 2.5 s, less the start-up
    assert pose.linear == pytest.approx(v, abs=0.02) and pose.angular == pytest.approx(w, abs=0.05)
    # The emulator's own body agrees with the host's odometry.
    body = robot.body
    assert (body.x, body.y) == pytest.approx((pose.x, pose.y), abs=0.02)
    assert robot.state.base_controls_received > 50


def test_commands_are_applied_by_the_firmware(robot: VirtualKobuki) -> None:
    with SerialLink(SerialConfig(robot.path)) as link:
        link.write(k.encode(k.GeneralPurposeOutput(int(k.Gpio.LED1_GREEN)),
                            k.SoundSequence(k.SoundSequenceId.BUTTON),
                            k.SetControllerGain(True, 120.0, 0.5, 3.0), k.GetControllerGain()))
        packets = _collect(link, k.Parser(), 0.3)
    assert robot.state.gpio == int(k.Gpio.LED1_GREEN)
    assert robot.state.sounds == [k.SoundSequence(k.SoundSequenceId.BUTTON)]
    infos = [i for p in packets for i in p if isinstance(i, k.ControllerInfo)]
    assert infos == [k.ControllerInfo(True, 120.0, 0.5, 3.0)]


def test_unplugged_robot_is_reported_and_found_again_on_its_path(robot: VirtualKobuki) -> None:
    link = SerialLink(SerialConfig(robot.path)).open()
    assert _collect(link, k.Parser(), 0.2)
    robot.pty.unplug()
    with pytest.raises(LinkLostError):
        _collect(link, k.Parser(), 1.0)
    robot.pty.replug()
    link.open()
    assert _collect(link, k.Parser(), 0.3)
    link.close()


def test_silent_firmware_sends_nothing(robot: VirtualKobuki) -> None:
    robot.silent.set()
    with SerialLink(SerialConfig(robot.path)) as link:
        time.sleep(0.05)
        link.flush_input()
        assert _collect(link, k.Parser(), 0.3) == []
