"""Work that must never delay a command (the Rerun log, online learning) runs in a thread of its
own behind a small queue: when it cannot keep up, items are dropped and counted, never waited for."""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from typing import Generic, TypeVar

log = logging.getLogger(__name__)
Item = TypeVar("Item")
_DONE = object()


class OffPathWorker(Generic[Item]):
    def __init__(self, name: str, handler: Callable[[Item], None], capacity: int = 32) -> None:
        self.name, self.handler = name, handler
        self._queue: queue.Queue[object] = queue.Queue(capacity)
        self.submitted = self.dropped = self.handled = self.failed = 0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, item: Item) -> bool:
        """Hand `item` over without waiting; False (and counted) when the queue is full."""
        self.submitted += 1
        try:
            self._queue.put_nowait(item)
            return True
        except queue.Full:
            self.dropped += 1
            return False

    def _run(self) -> None:
        while (item := self._queue.get()) is not _DONE:
            try:
                self.handler(item)  # type: ignore[arg-type]
                self.handled += 1
            except Exception:
                self.failed += 1
                if self.failed <= 3:
                    log.exception("%s failed on an item (failure %d)", self.name, self.failed)

    def close(self, timeout: float = 5.0) -> bool:
        """Finish what is queued (up to `timeout` seconds); False if it had to be abandoned."""
        try:
            self._queue.put(_DONE, timeout=timeout)
        except queue.Full:
            return False
        self._thread.join(timeout)
        return not self._thread.is_alive()
