"""SIGINT/SIGTERM stop a process through a thread, never blocking inside a signal handler."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "support" / "signalled.py"
ROOT = Path(__file__).resolve().parents[2]


def start() -> subprocess.Popen[str]:
    process = subprocess.Popen([sys.executable, str(SCRIPT)], env={**os.environ, "PYTHONPATH": str(ROOT)},
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert process.stdout is not None
    lines = [process.stdout.readline() for _ in range(2)]
    assert lines[0].startswith("second call: this process already has a signal wake-up fd"), lines
    assert lines[1] == "ready\n", lines
    return process


def finish(process: subprocess.Popen[str], late_signals: bool = False) -> str:
    """What the process printed once it ended, which it must within 20 s; with exit status 0, or
    with `late_signals` (a storm still arriving) also killed by SIGTERM: the interpreter puts the
    default handlers back as it exits, so a signal landing after the stop has run ends it there."""
    try:
        out, errors = process.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        process.kill()
        out, errors = process.communicate()
        pytest.fail(f"still running 20 s after the signals: {out} {errors}")
    assert process.returncode in ((0, -signal.SIGTERM) if late_signals else (0,)), errors
    return out


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_one_signal_stops_it_from_the_stop_signals_thread(signum: int) -> None:
    process = start()
    process.send_signal(signum)
    assert finish(process) == "stopped by stop-signals after 1 call(s)\n"


def test_a_storm_of_sigterms_never_hangs_it() -> None:
    """Before, with `Event.set` in the handler, 300 SIGTERMs sent at once hung such a process in
    about 3 runs of 30 (the second handler waiting for the lock the first held); 20 runs here."""
    for _ in range(20):
        process = start()
        for _ in range(300):
            try:
                os.kill(process.pid, signal.SIGTERM)
            except ProcessLookupError:
                break
        out = finish(process, late_signals=True)
        assert out.startswith("stopped by stop-signals after "), out  # the stop ran, whatever ended it


def test_other_signals_reach_their_own_handler_and_do_not_stop_it() -> None:
    process = start()
    assert process.stdout is not None
    process.send_signal(signal.SIGUSR1)
    assert process.stdout.readline() == "usr1\n"
    assert process.poll() is None
    process.send_signal(signal.SIGTERM)
    assert finish(process) == "stopped by stop-signals after 1 call(s)\n"
