"""The code version recorded beside results and recordings."""

from __future__ import annotations

import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path


def code_version() -> str:
    """The git commit of the checkout this runs from (`-dirty` with local changes), or the
    installed package's version where there is no git checkout."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=12"],
                             cwd=Path(__file__).resolve().parent, capture_output=True, text=True, timeout=10,
                             check=True)
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        try:
            return f"ease-locobot {version('ease-locobot')}"
        except PackageNotFoundError:
            return "unknown"
