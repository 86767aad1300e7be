"""Finding the processes a supervisor started, from /proc (they are its children, or orphans)."""

from __future__ import annotations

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
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if state != "Z" and all(word in argv for word in wanted):
            found.append(int(entry.name))
    return found
