"""What every emulated device shares: a firmware loop in a thread, started and stopped cleanly."""

from __future__ import annotations

import logging
import threading
from typing import Self

log = logging.getLogger(__name__)


class EmulatedDevice:
    """Subclasses implement `_run()` (loop until `_stop` is set) and may extend `_shutdown()`."""

    THREAD_NAME = "emulated-device"

    def __init__(self) -> None:
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> Self:
        self._thread = threading.Thread(target=self._guarded_run, name=self.THREAD_NAME, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self._shutdown()

    def _guarded_run(self) -> None:
        try:
            self._run()
        except Exception:  # a dead firmware thread must be loud, not silent
            log.exception("%s stopped on an error", self.THREAD_NAME)
            raise

    def _run(self) -> None:
        raise NotImplementedError

    def _shutdown(self) -> None:
        """Release what the device holds (its pty, its bus) after the loop has ended."""

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()
