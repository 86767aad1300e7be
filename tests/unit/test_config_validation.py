"""Config values are checked on load: a value that would switch a safety rule off (an infinite
watchdog, a zero deceleration, a NaN or above-physical speed limit) or end a driver later (a
baud rate the link cannot set, a string period, a zero rate) is refused with the file, the key,
the value and what is allowed, and the driver process exits 2 with that one line."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import pytest
from drive_configs import emulated_config

from drivers.locobot.config import RULES, ConfigError, load_drive_config, parse_drive_config
from robot_core.safety import BaseLimits

ROOT = Path(__file__).resolve().parents[2]
EASE = str(Path(sys.executable).parent / "ease")


def refusal(tmp_path: Path, toml: str) -> str:
    """The message of the ConfigError that loading `toml` from a file raises."""
    path = tmp_path / "bad.toml"
    path.write_text(toml)
    with pytest.raises(ConfigError) as refused:
        load_drive_config(path)
    message = str(refused.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    return message.removeprefix(f"{path}: ")


# One case per class of bad value in the finding, and the message that names key and range.
FINDING = {
    "infinite watchdog": ("[base.limits]\nwatchdog_s = inf",
                          "[base.limits] watchdog_s = inf: must be a number more than 0 and at most 1 s"),
    "zero deceleration": ("[base.limits]\ndecel_linear = 0",
                          "[base.limits] decel_linear = 0: must be a number more than 0 m/s^2, finite"),
    "NaN max_linear": ("[base.limits]\nmax_linear = nan",
                       "[base.limits] max_linear = nan: must be a number from 0 to 0.7 m/s"),
    "max_linear above the Kobuki's": ("[base.limits]\nmax_linear = 5.0",
                                      "[base.limits] max_linear = 5.0: must be a number from 0 to 0.7 m/s"),
    "max_angular above 180 deg/s": ("[base.limits]\nmax_angular = 4.0",
                                    "[base.limits] max_angular = 4.0: must be a number from 0 to "
                                    "3.141592654 rad/s"),
    "Kobuki baud": ("[base]\nbaud = 12345", "[base] baud = 12345: must be 115200"),
    "Dynamixel baud": ("[arm]\nbaud = 12345", "[arm] baud = 12345: must be one of 9600, 57600, 115200, "
                       "1000000, 2000000, 3000000, 4000000"),
    "string period": ('[base]\nreconnect_period_s = "2"',
                      '[base] reconnect_period_s = "2": must be a number more than 0 and at most 60 s'),
    "string max_linear": ('[base.limits]\nmax_linear = "fast"',
                          '[base.limits] max_linear = "fast": must be a number from 0 to 0.7 m/s'),
    "bool as a number": ("[base.limits]\naccel_linear = true",
                         "[base.limits] accel_linear = true: must be a number more than 0 m/s^2"),
    "arm rate_hz 0": ("[arm]\nrate_hz = 0", "[arm] rate_hz = 0: must be a number from 1 to 1000 Hz"),
    "CANopen rate_hz 0": ('[base]\ntype = "canopen"\nrate_hz = 0',
                          "[base] rate_hz = 0: must be a number from 10 to 1000 Hz"),
    "camera fps 0": ("[camera]\nfps = 0", "[camera] fps = 0: must be a number from 1 to 1000 fps"),
    "camera fps inf": ("[camera]\nfps = inf", "[camera] fps = inf: must be a number from 1 to 1000 fps"),
}


@pytest.mark.parametrize("toml, expected", FINDING.values(), ids=FINDING.keys())
def test_the_findings_bad_values_are_refused_naming_key_and_range(tmp_path: Path, toml: str,
                                                                   expected: str) -> None:
    assert refusal(tmp_path, toml).startswith(expected)


OTHERS = {
    "float where an integer is wanted": ("[camera]\nwidth = 96.0",
                                         "[camera] width = 96.0: must be an integer"),
    "image too large": ("[camera]\nheight = 100000", "[camera] height = 100000: must be an integer from 1 "
                        "to 4096 pixels"),
    "JPEG quality 0": ("[camera]\njpeg_quality = 0", "[camera] jpeg_quality = 0: must be an integer from 1 "
                       "to 100"),
    "unknown encoding": ('[camera]\nencoding = "png"', '[camera] encoding = "png": must be one of "raw", '
                         '"jpeg"'),
    "bool camera source": ("[camera]\nsource = true", "[camera] source = true: must be a device path"),
    "negative camera index": ("[camera]\nsource = -1", "[camera] source = -1: must be a device path"),
    "unknown arm model": ('[arm]\nmodel = "wx9000"', '[arm] model = "wx9000": must be one of '
                          '"locobot_wx250s", "locobot_wx200"'),
    "latency timer beyond FTDI's": ("[arm]\nlatency_timer_ms = 0", "[arm] latency_timer_ms = 0: must be a "
                                    "number from 1 to 255 ms"),
    "CANopen node id 0": ('[base]\ntype = "canopen"\nleft_node = 0', "[base] left_node = 0: must be an "
                          "integer from 1 to 127"),
    "CANopen node id 128": ('[base]\ntype = "canopen"\nright_node = 128', "[base] right_node = 128: must be "
                            "an integer from 1 to 127"),
    "one drive for both wheels": ('[base]\ntype = "canopen"\nleft_node = 2',
                                  "[base] left_node and right_node are both 2"),
    "liveness shorter than the feedback": ("[base]\nliveness_s = 0.01", "[base] liveness_s = 0.01: must be "
                                           "a number more than 0.02 and at most 1 s"),
    "empty port": ('[base]\nport = ""', '[base] port = "": must be a non-empty string'),
    "string flag": ('[emulator]\nenabled = "yes"', '[emulator] enabled = "yes": must be true or false'),
    "section that is not a table": ("base = 5", "[base] must be a table, not 5"),
    "limits that are not a table": ("[base]\nlimits = 3", "[base.limits] must be a table, not 3"),
    "base type that is not a string": ("[base]\ntype = []", "[base] type must be 'kobuki' or 'canopen'"),
}


@pytest.mark.parametrize("toml, expected", OTHERS.values(), ids=OTHERS.keys())
def test_other_bad_values_are_refused_too(tmp_path: Path, toml: str, expected: str) -> None:
    assert refusal(tmp_path, toml).startswith(expected)


def test_an_integer_is_a_float_where_a_float_is_wanted_and_the_limits_themselves_pass() -> None:
    config = parse_drive_config({
        "base": {"limits": {"max_linear": 0, "max_angular": math.pi, "watchdog_s": 1}},
        "camera": {"fps": 30, "source": 4},
        "arm": {"baud": 4_000_000, "rate_hz": 1000},
    })
    limits = config.base.limits
    assert (limits.max_linear, limits.watchdog_s) == (0.0, 1.0) and isinstance(limits.max_linear, float)
    assert config.camera.fps == 30.0 and isinstance(config.camera.fps, float) and config.camera.source == 4
    assert config.arm.baud == 4_000_000


def test_every_key_of_every_table_has_a_rule() -> None:
    """A key added to a config dataclass without a rule would go unchecked."""
    for cls, rules in RULES.items():
        assert set(rules) == {f.name for f in dataclasses.fields(cls)}, cls.__name__


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "configs").glob("*.toml")))
def test_every_shipped_config_passes(name: str) -> None:
    assert load_drive_config(ROOT / "configs" / name).base is not None


def test_the_tests_emulated_config_passes(tmp_path: Path) -> None:
    config = load_drive_config(emulated_config(tmp_path))
    assert config.camera is not None and config.camera.fps == 15.0


@pytest.mark.parametrize("field, value", [("watchdog_s", math.inf), ("decel_angular", 0.0),
                                          ("max_linear", math.nan), ("max_linear", 5.0),
                                          ("max_angular", "fast")])
def test_base_limits_built_in_code_are_checked_too(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"BaseLimits {field} = "):
        BaseLimits(**{field: value})


# The finding's bad values through the real driver processes: before, the base drove on them, the
# arm and a string period gave a traceback, and the camera reported 'running 0 Hz' and exited 0.
PROCESS_CASES = {
    "base driver, infinite watchdog": (
        [sys.executable, "-m", "drivers.locobot.run", "base"], "[base.limits]\nwatchdog_s = inf\n",
        "[base.limits] watchdog_s = inf: must be a number more than 0 and at most 1 s"),
    "arm driver, unsupported baud": (
        [sys.executable, "-m", "drivers.locobot.run", "arm"], "[arm]\nbaud = 12345\n",
        "[arm] baud = 12345: must be one of 9600"),
    "camera driver, fps 0": (
        [sys.executable, "-m", "drivers.locobot.run", "camera"], "[camera]\nfps = 0\n",
        "[camera] fps = 0: must be a number from 1 to 1000 fps"),
    "ease drive, string max_linear": (
        [EASE, "drive"], '[base.limits]\nmax_linear = "fast"\n',
        '[base.limits] max_linear = "fast": must be a number from 0 to 0.7 m/s'),
}


@pytest.mark.parametrize("command, toml, expected", PROCESS_CASES.values(), ids=PROCESS_CASES.keys())
def test_a_driver_given_a_bad_config_exits_2_with_one_line(tmp_path: Path, bus_port: int, command: list[str],
                                                           toml: str, expected: str) -> None:
    config = tmp_path / "bad.toml"
    config.write_text(toml)
    result = subprocess.run([*command, "--config", str(config)], capture_output=True, text=True,
                            timeout=60, cwd=ROOT)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{config}: {expected}" in lines[0], result.stderr
