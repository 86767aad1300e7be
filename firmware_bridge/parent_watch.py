"""A supervised process ends with its supervisor.

`ease drive` and `ease sim` start every node as a child process. If the supervisor itself is
killed (SIGKILL, the OOM killer) its children would run on as orphans: drivers holding the
serial ports with nobody to restart or stop them, an emulator nobody reads. So the supervisor
names itself in the child's environment, and the child asks the kernel (Linux's
PR_SET_PDEATHSIG) to send it SIGTERM when that parent dies: the child then stops the way it does
on Ctrl-C (a driver commands its device to stop first).

The kernel's notion of "parent" is the thread that started the child, so supervisors start
children from their main thread only.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

PARENT_ENV = "EASE_SUPERVISOR_PID"
_PR_SET_PDEATHSIG = 1


def supervised_environment(environment: dict[str, str]) -> dict[str, str]:
    """`environment` for a child that must end with this process."""
    return {**environment, PARENT_ENV: str(os.getpid())}


def die_with_supervisor() -> None:
    """Called first thing in a node's main: if a supervisor started this process, be sent
    SIGTERM when it dies (and at once if it already has). Not inherited by this process's own
    children: they get their own from whoever supervises them."""
    value = os.environ.pop(PARENT_ENV, None)
    if value is None or not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
        return  # not allowed here (a sandbox): the orphan case stays as it was
    if os.getppid() != int(value):  # the supervisor died before the request was in place
        os.kill(os.getpid(), signal.SIGTERM)
