"""Spawned worker processes that leave Ctrl-C to the process that started them.

A terminal sends Ctrl-C (SIGINT) to its whole process group: `ease eval` or `ease train` and
every worker it spawned. The parent decides what an interrupt means (keep the finished episodes,
save a checkpoint) and ends its workers itself; a worker that raised its own KeyboardInterrupt
printed a traceback over the parent's sentence.

Ignoring SIGINT in the worker's own code (a pool initializer) leaves a window: a spawned Python
takes seconds to import torch and the project before any of its code runs, and a Ctrl-C in those
seconds still raised there (CI saw it: a worker of `ease eval` that had not finished starting).
So the worker is started with SIGINT already ignored: an ignored signal stays ignored across
exec, and Python installs its KeyboardInterrupt handler only where SIGINT was at its default.
The parent ignores SIGINT only for the fork-exec of each start (milliseconds).
"""

from __future__ import annotations

import contextlib
import multiprocessing.context
import signal
import threading
from collections.abc import Iterator


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored in this process inside (and so in any process started inside). Only the
    main thread may set a handler; elsewhere SIGINT already goes to the main thread's handler
    and this leaves it as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)


class CtrlCDeafProcess(multiprocessing.context.SpawnProcess):
    """A spawned process that ignores SIGINT from its first instruction."""

    def start(self) -> None:
        with _sigint_ignored():
            super().start()


class CtrlCDeafSpawnContext(multiprocessing.context.SpawnContext):
    """The spawn start method, its processes deaf to Ctrl-C: give it as a pool's mp_context."""

    Process = CtrlCDeafProcess  # type: ignore[assignment]


def ctrl_c_deaf_spawn() -> CtrlCDeafSpawnContext:
    """A spawn context whose workers leave Ctrl-C to this process (see the module's docstring)."""
    return CtrlCDeafSpawnContext()
