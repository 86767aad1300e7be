"""Running the installed rerun-sdk's command-line tool: its path, and a run with a time limit that
stops the whole process group."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path


def rerun_cli() -> str:
    """The rerun executable of the installed rerun-sdk (the version the .rrd files were written with)."""
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.is_file() else "rerun"


def run_bounded(command: list[str], timeout: float) -> tuple[int, str]:
    """(exit status, stderr) of `command`, killed with all its children after `timeout` s: `rerun`
    is a launcher that runs the real tool as a child, and killing only the launcher (as
    subprocess.run's timeout does) would leave that child spinning."""
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        _, stderr = process.communicate(timeout=timeout)
    except BaseException:  # the timeout, or Ctrl-C: the child goes too
        with contextlib.suppress(ProcessLookupError):  # the group may be gone already
            os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        raise
    return process.returncode, stderr
