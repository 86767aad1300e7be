"""What every benchmark records beside its figures: the machine, the date and the command."""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).parent / "results"


def finish(name: str, record: dict[str, Any], *, quick: bool, **machine: str) -> None:
    """Print the record and, unless it was a quick run, write `results/<name>.json`."""
    record["machine"] = {"cpus": os.cpu_count(), "python": platform.python_version(), **machine}
    record["date"] = time.strftime("%Y-%m-%d")
    record["command"] = " ".join([f"python benchmarks/{Path(sys.argv[0]).name}", *sys.argv[1:]])
    print(json.dumps(record, indent=2))
    if not quick:
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / f"{name}.json").write_text(json.dumps(record, indent=2) + "\n")
