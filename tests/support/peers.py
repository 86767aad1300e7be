"""A subprocess whose output is collected in the background, for tests that run real processes."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path


class Peer:
    """A subprocess whose stdout lines and stderr are collected in the background (so a chatty
    process never blocks on a full pipe)."""

    def __init__(self, args: list[str], env: dict[str, str]) -> None:
        self.process = subprocess.Popen(
            args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )
        self.lines: list[str] = []
        self._stderr_lines: list[str] = []
        self._ready = threading.Event()
        self._changed = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()
        self._stderr_reader = threading.Thread(target=self._read_stderr, daemon=True)
        self._stderr_reader.start()

    def _read_stderr(self) -> None:
        assert self.process.stderr is not None
        for line in self.process.stderr:
            self._stderr_lines.append(line)

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            with self._changed:
                self.lines.append(line.rstrip("\n"))
                self._changed.notify_all()
            if line.startswith("ready"):
                self._ready.set()

    def wait_ready(self, timeout: float = 30.0) -> None:
        if not self._ready.wait(timeout):
            raise AssertionError(f"peer not ready: {self.stderr_text()}")

    def wait_lines(self, predicate: Callable[[list[str]], bool], timeout: float) -> bool:
        with self._changed:
            return self._changed.wait_for(lambda: predicate(self.lines), timeout)

    def stderr_text(self) -> str:
        """What the process has written to stderr so far (all of it once it has ended)."""
        if self.process.poll() is not None:
            self._stderr_reader.join(5)
        return "".join(self._stderr_lines)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait(10)

    def terminate(self, timeout: float = 10.0) -> int | None:
        """SIGTERM (a clean stop), then SIGKILL if it does not end in time."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(10)
        return self.process.returncode


def start_router_process(config: Path) -> Peer:
    """`ease router --config CONFIG` as a process, once it says it is ready."""
    router = Peer([sys.executable, "-m", "ease_cli.main", "router", "--config", str(config)],
                  {**os.environ, "PYTHONUNBUFFERED": "1"})
    assert router.wait_lines(lambda lines: any(line.startswith("ease router: ready") for line in lines),
                             30), router.stderr_text()
    return router
