"""The backstops of a supervised process: it notices its orphaning without the kernel's signal,
and a stop that gets stuck ends the process with its stacks printed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from processes import alive
from waiting import wait_for

from firmware_bridge.parent_watch import PARENT_ENV, supervised_environment

SCRIPT = Path(__file__).resolve().parents[1] / "support" / "supervised.py"
ROOT = Path(__file__).resolve().parents[2]


def start(*args: str, **kwargs: object) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, str(SCRIPT), *args], env=env, text=True,
                            **kwargs)  # type: ignore[call-overload]


def test_a_stuck_stop_ends_the_process_with_its_stacks() -> None:
    started = time.monotonic()
    stuck = start("stuck", stderr=subprocess.PIPE)
    try:
        _, errors = stuck.communicate(timeout=60)
    finally:
        stuck.kill()
    assert stuck.returncode == 1, errors
    # The first deadline (1 s) stood, not the second request's 60 s (a generous bound: start-up).
    assert time.monotonic() - started < 30
    assert "shutting_down_the_device" in errors  # the stack says where it was stuck


def test_an_orphan_that_cannot_take_the_signal_still_notices(tmp_path: Path) -> None:
    """The orphan ignores SIGTERM (so the kernel's parent-death signal does nothing) and learns
    from watch_supervisor that its supervisor was killed."""
    pid_file, orphaned = tmp_path / "pid", tmp_path / "orphaned"
    supervisor = start("supervisor", str(pid_file), str(orphaned))
    child = None
    try:
        assert wait_for(lambda: supervisor.poll() is not None or pid_file.exists()
                        and pid_file.read_text() != "", 60)
        assert supervisor.poll() is None
        child = int(pid_file.read_text())
        assert not orphaned.exists()  # supervised, it carries on
        supervisor.kill()
        supervisor.wait(10)
        assert wait_for(orphaned.exists, 30)
        assert wait_for(lambda: not alive(child), 10)
    finally:
        supervisor.kill()
        if child is not None and alive(child):
            os.kill(child, signal.SIGKILL)


def test_a_supervisor_names_itself_in_its_childrens_environment() -> None:
    environment = supervised_environment({"PATH": "/bin"})
    assert environment == {"PATH": "/bin", PARENT_ENV: str(os.getpid())}
