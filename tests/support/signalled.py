"""A process for the stop-signal tests: `python signalled.py`.

Stops the way a driver does (`call_on_stop_signals` setting an event that its main loop waits
on, a short wait at a time, so the signals land while the event's lock is held). Prints `ready`,
then on stopping the stop action's thread and how many times the action ran; SIGUSR1 (handled
too, so it also reaches the wake-up pipe) prints `usr1` and must not stop it.
"""

from __future__ import annotations

import signal
import sys
import threading

from firmware_bridge.stop_signals import call_on_stop_signals

stop = threading.Event()
calls: list[str] = []


def begin_stop() -> None:
    calls.append(threading.current_thread().name)
    stop.set()


def main() -> int:
    call_on_stop_signals(begin_stop)
    signal.signal(signal.SIGUSR1, lambda *_: print("usr1", flush=True))
    try:
        call_on_stop_signals(begin_stop)
    except RuntimeError as exc:
        print(f"second call: {exc}", flush=True)
    print("ready", flush=True)
    while not stop.wait(0.0005):
        pass
    print(f"stopped by {calls[0]} after {len(calls)} call(s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
