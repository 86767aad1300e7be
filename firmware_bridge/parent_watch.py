"""A supervised process ends with its supervisor.

`ease drive` and `ease sim` start every node as a child process. If the supervisor itself is
killed (SIGKILL, the OOM killer) its children would run on as orphans: drivers holding the
serial ports with nobody to restart or stop them, an emulator nobody reads. So the supervisor
names itself in the child's environment, and the child asks the kernel (Linux's
PR_SET_PDEATHSIG) to send it SIGTERM when that parent dies: the child then stops the way it does
on Ctrl-C (a driver commands its device to stop first).

The kernel's notion of "parent" is the thread that started the child, so supervisors start
children from their main thread only.

Two backstops for a driver, whose device must not be left to an orphan (CI once saw an orphaned
base driver still running 10 s after its supervisor was killed, and nothing to say why):
`watch_supervisor` notices the orphaning itself (its parent changes) in case the signal was not
handled, and `stop_within` bounds the stop that follows, however it began: a stop stuck past
its deadline prints every thread's stack and ends the process (a C-level watchdog of
faulthandler's, so it fires even while the interpreter is stuck in native code).
"""

from __future__ import annotations

import ctypes
import faulthandler
import os
import signal
import sys
import threading
import time
from collections.abc import Callable

PARENT_ENV = "EASE_SUPERVISOR_PID"
_PR_SET_PDEATHSIG = 1


def supervised_environment(environment: dict[str, str]) -> dict[str, str]:
    """`environment` for a child that must end with this process."""
    return {**environment, PARENT_ENV: str(os.getpid())}


def die_with_supervisor() -> int | None:
    """Called first thing in a node's main: if a supervisor started this process, be sent
    SIGTERM when it dies (and at once if it already has). Returns the supervisor's pid (None
    when unsupervised). Not inherited by this process's own children: they get their own from
    whoever supervises them."""
    value = os.environ.pop(PARENT_ENV, None)
    if value is None:
        return None
    supervisor = int(value)
    if not sys.platform.startswith("linux"):
        return supervisor
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
        return supervisor  # not allowed here (a sandbox): watch_supervisor still notices
    if os.getppid() != supervisor:  # the supervisor died before the request was in place
        os.kill(os.getpid(), signal.SIGTERM)
    return supervisor


def watch_supervisor(supervisor: int, on_orphaned: Callable[[], None], period_s: float = 0.5) -> None:
    """Call `on_orphaned` (from a daemon thread) once this process's parent is no longer
    `supervisor`: the signal's backstop, for a process that missed or could not handle it."""

    def watch() -> None:
        while os.getppid() == supervisor:
            time.sleep(period_s)
        on_orphaned()

    threading.Thread(target=watch, name="supervisor-watch", daemon=True).start()


def stop_within(deadline_s: float) -> None:
    """A stop has begun: if this process has not ended `deadline_s` s from now, print every
    thread's stack to stderr and exit with status 1. Safe to call more than once (the first
    deadline stands)."""
    # Not a blocking lock: a second signal's handler can run on the main thread inside the
    # first's, and would wait for itself.
    if not _deadline_once.acquire(blocking=False):
        return
    faulthandler.dump_traceback_later(deadline_s, exit=True)


_deadline_once = threading.Lock()  # taken by the first stop_within, never released
