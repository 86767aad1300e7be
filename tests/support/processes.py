"""Finding the processes a supervisor started, from /proc (they are its children, or orphans)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def pids_running(*words: str) -> list[int]:
    """Pids of the processes whose command line holds every one of `words` as an argument."""
    wanted = [word.encode() for word in words]
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if alive(int(entry.name)) and all(word in argv for word in wanted):
            found.append(int(entry.name))
    return found


def _state_and_parent(pid: int) -> tuple[str, int] | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return fields[0], int(fields[1])


def children_of(parent: int) -> list[int]:
    """Pids of the live (not zombie) child processes of `parent`."""
    return [int(entry.name) for entry in Path("/proc").iterdir() if entry.name.isdigit()
            and (found := _state_and_parent(int(entry.name))) and found[0] != "Z" and found[1] == parent]


def alive(pid: int) -> bool:
    """Whether `pid` is a process that has not exited (a zombie has)."""
    found = _state_and_parent(pid)
    return found is not None and found[0] != "Z"


def describe(pid: int) -> str:
    """What a process that should have ended is doing: its state and signal masks from /proc,
    and its Python stacks (py-spy, beside this interpreter) when it can be read."""
    lines = []
    try:
        status = Path(f"/proc/{pid}/status").read_text().splitlines()
        lines += [line for line in status if line.split(":")[0] in
                  ("State", "PPid", "SigPnd", "ShdPnd", "SigBlk", "SigIgn", "SigCgt")]
    except OSError as exc:
        return f"pid {pid}: {exc}"
    py_spy = Path(sys.executable).parent / "py-spy"
    if py_spy.exists():
        try:
            dump = subprocess.run([str(py_spy), "dump", "--pid", str(pid)], capture_output=True,
                                  text=True, timeout=30)
            lines.append(dump.stdout + dump.stderr)
        except subprocess.TimeoutExpired:
            lines.append("py-spy dump timed out")
    return f"pid {pid}:\n" + "\n".join(lines)
