"""Reading .rrd files back with the rerun CLI of the installed rerun-sdk."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

RERUN = str(Path(sys.executable).parent / "rerun")


def printed(path: Path) -> str:
    """`rerun rrd print --verbose`: every entity and component in the file, as text."""
    result = subprocess.run([RERUN, "rrd", "print", "--verbose", str(path)], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    return result.stdout + result.stderr


def verified(path: Path) -> bool:
    """`rerun rrd verify`: the file loads and is interpreted without error."""
    result = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, timeout=120)
    return result.returncode == 0
