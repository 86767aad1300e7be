"""Few large chunks instead of one per logged row. Measured on a 60-s session: the SDK's default
batching wrote 1,617 chunks (`rerun rrd stats`: 10.4x the optimum), and the web viewer took
90-180 s to show it all on 2 cores; `rerun rrd optimize` merges them (keeping the blueprint)."""

from __future__ import annotations

import logging
import subprocess
from datetime import timedelta
from pathlib import Path

import rerun as rr

from ease_agent.review.rerun_tool import rerun_cli, run_bounded

log = logging.getLogger(__name__)


def batcher() -> rr.ChunkBatcherConfig:
    """Batch for a second, not the SDK's 0.2 s: five times fewer chunks while the session runs, and
    an agent that dies loses at most a second of its log."""
    return rr.ChunkBatcherConfig(flush_tick=timedelta(seconds=1.0), flush_num_bytes=8 << 20)


def optimise(path: Path, timeout: float = 120.0) -> bool:
    """Rewrite `path` in place as `rerun rrd optimize` does; True when it did. A failure keeps the
    file as it was (readable, only slower to open) and says why."""
    partial = path.with_suffix(".rrd.optimising")
    try:
        returncode, stderr = run_bounded([rerun_cli(), "rrd", "optimize", str(path), "-o", str(partial)],
                                         timeout)
    except (OSError, subprocess.TimeoutExpired) as exc:
        returncode, stderr = -1, str(exc)
    if returncode != 0 or not partial.is_file():
        partial.unlink(missing_ok=True)
        log.warning("%s left unoptimised (slower to open): rerun rrd optimize: %s", path,
                    stderr.strip()[-300:])
        return False
    partial.replace(path)
    return True
