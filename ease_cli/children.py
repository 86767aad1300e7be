"""Child processes of a composing command (`ease drive`, `ease sim`): each node its own process,
started with spawn semantics (a fresh interpreter, never a fork of one holding a Zenoh session),
its stderr echoed with a prefix and the last lines kept for error messages, stopped politely
(SIGTERM) and then firmly."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field

from ease_cli.options import UsageError
from firmware_bridge.bus.options import bus_arguments
from firmware_bridge.parent_watch import supervised_environment

__all__ = ["Child", "bus_arguments", "describe_exit", "spawn", "stop"]


def describe_exit(returncode: int) -> str:
    """A process's end in words: "exit status 1", "killed by SIGKILL"."""
    if returncode < 0:
        try:
            return f"killed by {signal.Signals(-returncode).name}"
        except ValueError:
            return f"killed by signal {-returncode}"
    return f"exit status {returncode}"


@dataclass
class Child:
    name: str
    process: subprocess.Popen[str]
    errors: list[str] = field(default_factory=list)  # the last stderr lines
    output: list[str] = field(default_factory=list)  # the last stdout lines
    ready: threading.Event = field(default_factory=threading.Event)
    reported: bool = False
    echo: bool = True

    def _pump_stderr(self) -> None:
        assert self.process.stderr is not None
        for line in self.process.stderr:
            self.errors.append(line.rstrip())
            del self.errors[:-20]
            if self.echo:
                sys.stderr.write(f"[{self.name}] {line}")

    def _pump_stdout(self, ready_prefix: str) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.output.append(line.rstrip())
            del self.output[:-50]
            if line.startswith(ready_prefix):
                self.ready.set()

    def wait_ready(self, timeout: float, what: str) -> None:
        """Wait for the child's ready line; a clear error naming `what` if it never comes."""
        deadline = time.monotonic() + timeout
        while not self.ready.wait(0.2):
            if self.process.poll() is not None or time.monotonic() > deadline:
                problem = " / ".join(self.errors[-3:]) or f"exit status {self.process.poll()}"
                raise UsageError(f"{what} did not start: {problem}")


def spawn(name: str, command: list[str], ready_prefix: str = "ready", echo: bool = True) -> Child:
    # The child ends with this process even if it is killed (firmware_bridge/parent_watch.py).
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=supervised_environment({**os.environ, "PYTHONUNBUFFERED": "1"}))
    child = Child(name, process, echo=echo)
    threading.Thread(target=child._pump_stderr, daemon=True).start()
    threading.Thread(target=child._pump_stdout, args=(ready_prefix,), daemon=True).start()
    return child


def stop(children: list[Child], timeout: float, command: str) -> None:
    """SIGTERM each running child, wait up to `timeout` in all, then kill what is left."""
    for child in children:
        if child.process.poll() is None:
            child.process.terminate()
    deadline = time.monotonic() + timeout
    for child in children:
        try:
            child.process.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            print(f"{command}: {child.name} did not stop in {timeout:g} s; killing it", file=sys.stderr)
            child.process.kill()
            child.process.wait(5)
