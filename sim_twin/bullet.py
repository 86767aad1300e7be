"""pybullet, imported and connected without its banners.

pybullet's C extension writes "pybullet build time: ..." to the C-level stderr when it is
imported, once in every process that loads the twin, and "argv[0]=" to stdout on every connect.
A user reads that as a warning, and it lands in the middle of `--help` output and of the
messages our child processes' stderr is echoed for. Every module of the twin takes pybullet from
here: the import (and the world's connect) runs with file descriptors 1 and 2 pointed at
/dev/null, and C's stdio buffers are flushed before they are pointed back (a pipe is
block-buffered, so a line would otherwise come out later). Python's own streams are flushed
first, so nothing of ours is lost.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator

_LIBC = ctypes.CDLL(None)


@contextlib.contextmanager
def quiet_c_output() -> Iterator[None]:
    """Silence C-level stdout and stderr (file descriptors 1 and 2) for a moment."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    quiet = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in saved:
            os.dup2(quiet, fd)
        yield
    finally:
        _LIBC.fflush(None)  # out of C's buffers while they still go to /dev/null
        for fd, original in saved.items():
            os.dup2(original, fd)
            os.close(original)
        os.close(quiet)


with quiet_c_output():
    import pybullet as p

    # Imported here too: it imports pybullet, so it must not be the first to.
    from pybullet_utils.bullet_client import BulletClient

__all__ = ["BulletClient", "p", "quiet_c_output"]
