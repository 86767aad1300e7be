"""SIGINT and SIGTERM ask a process to stop, from a thread rather than a signal handler.

A Python signal handler runs on the main thread between two bytecodes of whatever it
interrupted. `threading.Event.set()` takes the event's lock, which is not reentrant: a handler
that sets an event can interrupt the main thread while that lock is already held (inside
`Event.wait`, or inside the previous signal's `set`) and then wait for itself forever. CI saw it:
an orphaned base driver got several SIGTERMs, the second one's handler blocked on the lock the
first still held, so the driver neither stopped the base nor reached its stop deadline (a storm
of 300 SIGTERMs hangs such a process in about one run in ten, `tests/unit/test_stop_signals.py`).

So the handler here does nothing in Python: `signal.set_wakeup_fd` has the C-level handler write
the signal's number to a pipe, and a daemon thread reading that pipe calls the stop action, where
taking a lock is an ordinary wait.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Iterable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _do_nothing(signum: int, frame: object) -> None:
    """A Python-level handler must exist (else the default action ends the process); the work is
    done by the thread that reads the wake-up pipe."""


def call_on_stop_signals(action: Callable[[], None], signals: Iterable[int] = STOP_SIGNALS) -> None:
    """From now on, call `action` from a daemon thread ("stop-signals") each time one of `signals`
    arrives. `action` may run more than once (one call per signal) and must be idempotent.

    Main thread only (as `signal.signal`), once per process: it takes the process's wake-up fd,
    which asyncio also uses, so not for a process that runs an event loop."""
    wanted = frozenset(int(signum) for signum in signals)
    read_end, write_end = os.pipe()
    os.set_blocking(write_end, False)  # the C handler must never block on a full pipe
    # Taken first: a signal between the two steps is then written to the pipe, not lost.
    previous = signal.set_wakeup_fd(write_end, warn_on_full_buffer=False)
    if previous != -1:
        signal.set_wakeup_fd(previous)
        os.close(read_end)
        os.close(write_end)
        raise RuntimeError("this process already has a signal wake-up fd (an event loop?)")
    for signum in wanted:
        signal.signal(signum, _do_nothing)

    def watch() -> None:
        while True:
            arrived = os.read(read_end, 256)
            if not arrived:
                return
            if wanted.intersection(arrived):
                action()

    threading.Thread(target=watch, name="stop-signals", daemon=True).start()
