"""A serial port in raw 8N1 mode, with termios: real ttys and pseudo-terminals alike.

No pyserial: the stack does its own serial I/O so that tests can run the real code path
against emulated firmware on a pseudo-terminal. Errors say what to do about them.
"""

from __future__ import annotations

import errno
import fcntl
import os
import select
import termios
import time
from dataclasses import dataclass

#: Standard rates this link can set (the Kobuki runs at 115200, Dynamixel buses at 1 Mbps).
BAUD_RATES: dict[int, int] = {
    rate: getattr(termios, f"B{rate}")
    for rate in (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600,
                 1000000, 1152000, 1500000, 2000000, 2500000, 3000000, 3500000, 4000000)
    if hasattr(termios, f"B{rate}")
}

# Errors that mean the device went away under us (USB unplugged, pty closed).
_GONE = {errno.EIO, errno.ENXIO, errno.ENODEV, errno.EBADF}


class SerialLinkError(OSError):
    """Base of every serial link error; its message says what to do."""


class DeviceMissingError(SerialLinkError):
    pass


class PermissionDeniedError(SerialLinkError):
    pass


class UnsupportedBaudRateError(SerialLinkError):
    pass


class DeviceBusyError(SerialLinkError):
    pass


class LinkLostError(SerialLinkError):
    """The device disappeared while open; `reopen()` once it is back."""


@dataclass(frozen=True)
class SerialConfig:
    path: str
    baud: int = 115200
    #: Refuse other openers (TIOCEXCL), as a second reader would steal bytes.
    exclusive: bool = True
    #: Shown when the device is missing, e.g. the udev rule that creates the link.
    udev_hint: str = ""


class SerialLink:
    def __init__(self, config: SerialConfig) -> None:
        if config.baud not in BAUD_RATES:
            supported = ", ".join(str(r) for r in BAUD_RATES)
            raise UnsupportedBaudRateError(
                f"{config.baud} baud is not supported for {config.path}; supported: {supported}"
            )
        self.config = config
        self._fd: int | None = None

    # -- opening -------------------------------------------------------------------------

    def open(self) -> SerialLink:
        path = self.config.path
        try:
            fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except FileNotFoundError:
            hint = f" {self.config.udev_hint}" if self.config.udev_hint else ""
            raise DeviceMissingError(
                f"serial device {path} does not exist: is the device plugged in and powered?{hint}"
            ) from None
        except PermissionError:
            raise PermissionDeniedError(
                f"no permission to open {path}: add your user to the group that owns it "
                f"(usually 'dialout': sudo usermod -aG dialout $USER, then log in again)"
            ) from None
        except OSError as exc:
            if exc.errno == errno.EBUSY:
                raise DeviceBusyError(f"{path} is in use by another process") from None
            raise SerialLinkError(f"cannot open {path}: {exc.strerror}") from None
        try:
            if self.config.exclusive:
                fcntl.ioctl(fd, termios.TIOCEXCL)
            self._configure(fd)
        except OSError as exc:
            os.close(fd)
            raise SerialLinkError(f"cannot configure {path} as a serial port: {exc.strerror}") from None
        self._fd = fd
        return self

    def _configure(self, fd: int) -> None:
        iflag, oflag, cflag, lflag, _, _, cc = termios.tcgetattr(fd)
        # Raw mode (what cfmakeraw does): no translation, no echo, no signals, 8 data bits,
        # no parity, one stop bit, no flow control.
        iflag &= ~(termios.IGNBRK | termios.BRKINT | termios.PARMRK | termios.ISTRIP
                   | termios.INLCR | termios.IGNCR | termios.ICRNL | termios.IXON
                   | termios.IXOFF | termios.IXANY)
        oflag &= ~termios.OPOST
        lflag &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG | termios.IEXTEN)
        cflag &= ~(termios.CSIZE | termios.PARENB | termios.CSTOPB | termios.CRTSCTS)
        cflag |= termios.CS8 | termios.CREAD | termios.CLOCAL
        cc[termios.VMIN] = 0
        cc[termios.VTIME] = 0
        speed = BAUD_RATES[self.config.baud]
        termios.tcsetattr(fd, termios.TCSANOW, [iflag, oflag, cflag, lflag, speed, speed, cc])
        termios.tcflush(fd, termios.TCIOFLUSH)

    def close(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                os.close(fd)
            except OSError:
                pass

    def reopen(self) -> SerialLink:
        self.close()
        return self.open()

    @property
    def is_open(self) -> bool:
        return self._fd is not None

    def fileno(self) -> int:
        return self._require_open()

    def __enter__(self) -> SerialLink:
        return self if self.is_open else self.open()

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- I/O -----------------------------------------------------------------------------

    def _require_open(self) -> int:
        if self._fd is None:
            raise LinkLostError(f"{self.config.path} is not open")
        return self._fd

    def _lost(self, exc: OSError | None) -> LinkLostError:
        self.close()
        reason = f" ({exc.strerror})" if exc is not None else ""
        return LinkLostError(f"serial device {self.config.path} disappeared{reason}")

    def read(self, max_bytes: int = 4096, timeout: float | None = 0.1) -> bytes:
        """Up to `max_bytes` that arrived within `timeout` s (b"" when none did)."""
        fd = self._require_open()
        try:
            readable, _, _ = select.select([fd], [], [], timeout)
            if not readable:
                return b""
            data = os.read(fd, max_bytes)
        except OSError as exc:
            if exc.errno in _GONE:
                raise self._lost(exc) from None
            if exc.errno == errno.EAGAIN:
                return b""
            raise
        if not data:  # readable but empty: the other end hung up
            raise self._lost(None)
        return data

    def read_exactly(self, size: int, timeout: float) -> bytes:
        """`size` bytes, or fewer if `timeout` s pass first."""
        deadline = time.monotonic() + timeout
        chunks, got = [], 0
        while got < size:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            chunk = self.read(size - got, remaining)
            chunks.append(chunk)
            got += len(chunk)
        return b"".join(chunks)

    def write(self, data: bytes, timeout: float = 1.0) -> None:
        """Write all of `data`, waiting for room in the driver's buffer for up to `timeout` s."""
        fd = self._require_open()
        view = memoryview(data)
        deadline = time.monotonic() + timeout
        while view:
            try:
                written = os.write(fd, view)
                view = view[written:]
            except BlockingIOError:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise SerialLinkError(f"write to {self.config.path} timed out") from None
                select.select([], [fd], [], remaining)
            except OSError as exc:
                if exc.errno in _GONE:
                    raise self._lost(exc) from None
                raise

    def flush_input(self) -> None:
        """Drop bytes received but not read (before a request whose reply we wait for)."""
        try:
            termios.tcflush(self._require_open(), termios.TCIFLUSH)
        except termios.error as exc:
            raise self._lost(OSError(exc.args[0], exc.args[1])) from None

    def drain(self) -> None:
        """Wait until everything written has left the port."""
        try:
            termios.tcdrain(self._require_open())
        except termios.error as exc:
            raise self._lost(OSError(exc.args[0], exc.args[1])) from None
