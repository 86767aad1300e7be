"""A pseudo-terminal that stands in for a USB serial device, unpluggable and replaceable."""

from __future__ import annotations

import contextlib
import errno
import os
import select
import termios
import time
import tty
from pathlib import Path

from firmware_bridge.links.serial import BAUD_RATES

_RATE_OF_SPEED = {speed: rate for rate, speed in BAUD_RATES.items()}


class PseudoTerminal:
    """The emulator holds the master side; the host opens `path` exactly like a real device.

    With `link` set, `path` is a stable symlink (like `/dev/kobuki`) that `replug()` points at
    a fresh pty, so a driver that reopens its configured path finds the device again.
    """

    def __init__(self, link: str | os.PathLike[str] | None = None) -> None:
        self._link = Path(link) if link is not None else None
        self._master: int | None = None
        self._slave: int | None = None
        self.slave_name = ""
        self.plug()

    def plug(self) -> None:
        master, slave = os.openpty()
        # Raw at once: with the default echo on, the emulator would read back its own output.
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.slave_name = os.ttyname(slave)
        if self._link is not None:
            temporary = self._link.with_name(self._link.name + ".new")
            with contextlib.suppress(FileNotFoundError):
                temporary.unlink()
            temporary.symlink_to(self.slave_name)
            temporary.replace(self._link)

    def unplug(self) -> None:
        """Like pulling the USB cable: the host's next read or write fails."""
        for fd in (self._master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None
        if self._link is not None:
            with contextlib.suppress(FileNotFoundError):
                self._link.unlink()

    def replug(self) -> None:
        self.unplug()
        self.plug()

    @property
    def path(self) -> str:
        return str(self._link) if self._link is not None else self.slave_name

    def line_rate(self) -> int | None:
        """The baud rate the host set on its end (None: unplugged, or a rate we do not name).
        A pty carries bytes at any rate; the emulators compare this with their own to behave like
        a UART at the wrong rate, which receives only garbage."""
        slave = self._slave
        if slave is None:
            return None
        try:
            speed = termios.tcgetattr(slave)[4]
        except (OSError, termios.error):
            return None
        return _RATE_OF_SPEED.get(speed)

    @property
    def plugged(self) -> bool:
        return self._master is not None

    def read(self, timeout: float = 0.0, max_bytes: int = 4096) -> bytes:
        """What the host wrote, waiting up to `timeout` s (also while unplugged: no busy loop)."""
        master = self._master  # read once: another thread may unplug meanwhile
        if master is None:
            time.sleep(timeout)
            return b""
        try:
            ready, _, _ = select.select([master], [], [], timeout)
            return os.read(master, max_bytes) if ready else b""
        except (OSError, ValueError) as exc:  # closed under us (EBADF), or hung up (EIO)
            if isinstance(exc, ValueError) or exc.errno in (errno.EIO, errno.EAGAIN, errno.EBADF):
                return b""
            raise

    def write(self, data: bytes) -> None:
        """Write what fits; like a UART with nobody listening, the rest is lost."""
        master = self._master
        if master is None:
            return
        with contextlib.suppress(BlockingIOError, OSError):
            os.write(master, data)

    def close(self) -> None:
        self.unplug()
