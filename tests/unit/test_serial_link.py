"""The termios serial link against real pseudo-terminals."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from emulators.pty import PseudoTerminal
from firmware_bridge.links.serial import (
    BAUD_RATES,
    DeviceMissingError,
    LinkLostError,
    PermissionDeniedError,
    SerialConfig,
    SerialLink,
    SerialLinkError,
    UnsupportedBaudRateError,
)


@pytest.fixture
def pty(tmp_path: Path):
    terminal = PseudoTerminal(tmp_path / "ttyTEST")
    yield terminal
    terminal.close()


@pytest.mark.parametrize("baud", [115200, 1_000_000])
def test_bytes_cross_both_ways_in_raw_mode(pty: PseudoTerminal, baud: int) -> None:
    every_byte = bytes(range(256)) * 4  # raw: no translation of CR, LF, XON, ^C ...
    with SerialLink(SerialConfig(pty.path, baud=baud)) as link:
        link.write(every_byte)
        received = b""
        deadline = time.monotonic() + 5
        while len(received) < len(every_byte) and time.monotonic() < deadline:
            received += pty.read(timeout=0.1)
        assert received == every_byte
        pty.write(every_byte)
        assert link.read_exactly(len(every_byte), timeout=5) == every_byte


def test_read_times_out_with_nothing(pty: PseudoTerminal) -> None:
    with SerialLink(SerialConfig(pty.path)) as link:
        started = time.monotonic()
        assert link.read(timeout=0.05) == b""
        assert time.monotonic() - started >= 0.05


def test_missing_device_names_the_path_and_the_udev_rule(tmp_path: Path) -> None:
    config = SerialConfig(str(tmp_path / "kobuki"), udev_hint="Install the Kobuki udev rule.")
    with pytest.raises(DeviceMissingError, match=r"kobuki does not exist.*udev rule"):
        SerialLink(config).open()


def test_unsupported_baud_rate_lists_the_supported_ones() -> None:
    with pytest.raises(UnsupportedBaudRateError, match="115200") as info:
        SerialLink(SerialConfig("/dev/null", baud=12345))
    assert "12345" in str(info.value)
    assert 1_000_000 in BAUD_RATES


@pytest.mark.skipif(os.geteuid() == 0, reason="root opens any device; permission cannot be denied")
def test_permission_denied_says_which_group_to_join(pty: PseudoTerminal) -> None:
    os.chmod(pty.slave_name, 0o600)
    with pytest.raises(PermissionDeniedError, match="dialout"):
        SerialLink(SerialConfig(pty.path)).open()


def test_a_file_that_is_not_a_tty_is_refused_clearly(tmp_path: Path) -> None:
    path = tmp_path / "not-a-tty"
    path.write_bytes(b"")
    with pytest.raises(SerialLinkError, match="as a serial port"):
        SerialLink(SerialConfig(str(path))).open()


def test_unplugging_is_reported_and_the_link_reopens_on_the_same_path(pty: PseudoTerminal) -> None:
    link = SerialLink(SerialConfig(pty.path)).open()
    pty.unplug()
    with pytest.raises(LinkLostError, match="disappeared"):
        for _ in range(10):
            link.read(timeout=0.05)
    assert not link.is_open
    with pytest.raises(DeviceMissingError):
        link.open()
    pty.plug()
    link.open()
    pty.write(b"back")
    assert link.read_exactly(4, timeout=2) == b"back"
    link.close()


def test_write_after_close_says_the_link_is_not_open(pty: PseudoTerminal) -> None:
    link = SerialLink(SerialConfig(pty.path)).open()
    link.close()
    with pytest.raises(LinkLostError, match="not open"):
        link.write(b"x")
