"""`ease doctor` against the emulated firmware: the emulated robot passes, and each injected fault
(a missing servo, a wrong baud rate, a port without permission, a dead router) fails its check with
the fix, while the checks it does not touch still pass. Real pseudo-terminals, a real bus."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from drive_configs import arm_config, canopen_config, emulated_config, kobuki_config

from emulators.virtual_dynamixel import LOCOBOT_WX250S_SERVOS, VirtualDynamixelBus
from emulators.virtual_kobuki import VirtualKobuki, VirtualKobukiConfig
from firmware_bridge.bus.profiles import free_port

pytestmark = pytest.mark.integration


#: Root opens any file whatever its mode: without these capabilities it is refused like anyone.
AS_ROOT_WITHOUT_OVERRIDE = ["setpriv", "--bounding-set=-dac_override,-dac_read_search"]


def doctor(config: Path, prefix: list[str] | None = None) -> tuple[int, dict[str, dict[str, str]]]:
    """Run `ease doctor --json`; its exit status and its findings by check name."""
    command = [*(prefix or []), sys.executable, "-m", "ease_cli.main", "doctor", "--config", str(config),
               "--json"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.stdout.strip(), done.stderr
    report = json.loads(done.stdout)
    assert report["ok"] == (done.returncode == 0)
    return done.returncode, {check["check"]: check for check in report["checks"]}


@pytest.fixture
def servo_bus(tmp_path: Path) -> Iterator[Callable[..., str]]:
    buses: list[VirtualDynamixelBus] = []

    def start(leave_out: tuple[int, ...] = ()) -> str:
        servos = tuple(s for s in LOCOBOT_WX250S_SERVOS if s.id not in leave_out)
        bus = VirtualDynamixelBus(servos, link=tmp_path / "ttyDXL")
        bus.start()
        buses.append(bus)
        return bus.path

    yield start
    for bus in buses:
        bus.stop()


def test_the_emulated_robot_passes(tmp_path: Path, bus_port: int) -> None:
    returncode, found = doctor(emulated_config(tmp_path))
    assert returncode == 0, found
    for check in ("bus", "kobuki port", "kobuki", "dynamixel port", "dynamixel servos", "camera"):
        assert found[check]["verdict"] == "pass", found[check]
    assert "firmware 1.2.0" in found["kobuki"]["detail"] and "4b4f4255" in found["kobuki"]["detail"]
    assert "11 of 11" in found["dynamixel servos"]["detail"]
    assert "colour only" in found["camera"]["detail"]  # the agent will steer without depth
    assert "emulated_robot" in found["bus"]["detail"]  # the emulator it started is on the bus


def test_a_missing_servo_is_named_with_its_joint(tmp_path: Path, servo_bus, bus_port: int) -> None:
    port = servo_bus(leave_out=(4,))
    returncode, found = doctor(arm_config(tmp_path, port))
    servos = found["dynamixel servos"]
    assert returncode == 1 and servos["verdict"] == "fail"
    assert "missing id(s) 4 (elbow)" in servos["detail"] and "cable" in servos["fix"]
    assert found["dynamixel port"]["verdict"] == "pass" and found["bus"]["verdict"] == "pass"


def test_a_wrong_baud_rate_is_found_and_the_right_one_named(tmp_path: Path, servo_bus, bus_port: int) -> None:
    port = servo_bus()
    config = arm_config(tmp_path, port)
    config.write_text(config.read_text() + "baud = 57600\n")
    returncode, found = doctor(config)
    servos = found["dynamixel servos"]
    assert returncode == 1 and servos["verdict"] == "fail"
    assert "no servo answered at 57600 baud" in servos["detail"]
    assert "set [arm] baud = 1000000" in servos["fix"]


def test_a_port_without_permission_says_which_group(tmp_path: Path, bus_port: int) -> None:
    robot = VirtualKobuki(VirtualKobukiConfig(link=tmp_path / "kobuki"))
    robot.start()
    try:
        os.chmod(os.path.realpath(robot.path), 0)  # nobody may open it, its owner included
        as_root = os.geteuid() == 0
        if as_root and shutil.which("setpriv") is None:
            pytest.skip("running as root without setpriv (util-linux): root opens a device of any mode")
        returncode, found = doctor(kobuki_config(tmp_path, robot.path),
                                   AS_ROOT_WITHOUT_OVERRIDE if as_root else None)
    finally:
        robot.stop()
    port = found["kobuki port"]
    assert returncode == 1 and port["verdict"] == "fail"
    assert "no permission to open" in port["detail"] and "usermod -aG" in port["fix"]
    assert found["kobuki"]["verdict"] == "skip"


def test_a_dead_router_is_reported_with_how_to_start_it(tmp_path: Path) -> None:
    folder, router_port = tmp_path / "certs", free_port()
    made = subprocess.run([sys.executable, "-m", "ease_cli.main", "certs", "--out", str(folder),
                           "--router-port", str(router_port)], capture_output=True, text=True, timeout=60)
    assert made.returncode == 0, made.stderr
    robot = VirtualKobuki(VirtualKobukiConfig(link=tmp_path / "kobuki"))
    robot.start()
    try:
        config = kobuki_config(folder, robot.path)
        config.write_text(config.read_text() + (folder / "drivers.toml").read_text())
        returncode, found = doctor(config)
    finally:
        robot.stop()
    assert returncode == 1 and found["bus"]["verdict"] == "fail"
    assert f"no router answers at tls/127.0.0.1:{router_port}" in found["bus"]["detail"]
    assert "ease router" in found["bus"]["fix"]
    assert found["kobuki"]["verdict"] == "pass"  # the devices are still checked


def test_the_emulated_canopen_base_passes_and_silent_drives_fail(tmp_path: Path, bus_port: int) -> None:
    """With [emulator] the CiA 402 drives run in the doctor's own process (virtual CAN is per
    process) and answer over SDO; without it nothing is on the channel, and each node says so."""
    config = canopen_config(tmp_path)
    returncode, found = doctor(config)
    assert returncode == 0, found
    assert "CiA 402 drive" in found["can node 1 (left wheel)"]["detail"]
    assert found["can node 2 (right wheel)"]["verdict"] == "pass"
    config.write_text(config.read_text().replace("enabled = true", "enabled = false"))
    returncode, found = doctor(config)
    assert returncode == 1 and found["can interface"]["verdict"] == "pass"
    for node in ("can node 1 (left wheel)", "can node 2 (right wheel)"):
        assert found[node]["verdict"] == "fail" and "no SDO answer" in found[node]["detail"]
        assert "node id" in found[node]["fix"]
