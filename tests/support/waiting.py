"""Polling for a condition in tests that watch other processes."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_for(predicate: Callable[[], bool], timeout: float = 3.0, poll: float = 0.02) -> bool:
    """True as soon as `predicate()` holds; False if it did not within `timeout` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll)
    return False
