"""Processes for the parent-watch tests: `python supervised.py MODE [FILES]`.

stuck                   begins a stop that never ends
supervisor PID ORPHAN   starts an `orphan` child supervised by it, then waits to be killed
orphan PID ORPHAN       ignores SIGTERM, writes its pid to PID, and when its supervisor is gone
                        writes ORPHAN and exits
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from firmware_bridge.parent_watch import (
    die_with_supervisor,
    stop_within,
    supervised_environment,
    watch_supervisor,
)


def shutting_down_the_device() -> None:
    stop_within(1.0)
    stop_within(60.0)  # a second stop request does not move the deadline
    time.sleep(120)


def orphan(pid_file: Path, orphaned: Path) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # the kernel's parent-death signal does nothing
    supervisor = die_with_supervisor()
    assert supervisor == os.getppid(), supervisor

    def on_orphaned() -> None:
        orphaned.write_text("orphaned")
        os._exit(0)

    watch_supervisor(supervisor, on_orphaned, period_s=0.1)
    pid_file.write_text(str(os.getpid()))
    time.sleep(120)


def main() -> None:
    mode, files = sys.argv[1], [Path(a) for a in sys.argv[2:]]
    if mode == "stuck":
        shutting_down_the_device()
    elif mode == "supervisor":
        subprocess.Popen([sys.executable, __file__, "orphan", *map(str, files)],
                         env=supervised_environment(dict(os.environ)))
        time.sleep(120)
    elif mode == "orphan":
        orphan(*files)


if __name__ == "__main__":
    main()
