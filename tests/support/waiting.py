"""Polling for a condition in tests that watch other processes."""

from __future__ import annotations

import time
import urllib.request
from collections.abc import Callable


def wait_for(predicate: Callable[[], bool], timeout: float = 3.0, poll: float = 0.02) -> bool:
    """True as soon as `predicate()` holds; False if it did not within `timeout` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll)
    return False


def serves(url: str) -> bool:
    """Whether `url` answers 200 now."""
    try:
        with urllib.request.urlopen(url, timeout=2) as response:
            return response.status == 200
    except OSError:
        return False


def publish_for(publisher, message, seconds: float, period: float = 0.05) -> None:  # type: ignore[no-untyped-def]
    """Publish `message` every `period` s for `seconds`, as an agent keeps a command alive."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        publisher.publish(message)
        time.sleep(period)


def collect(subscription, seconds: float) -> list:  # type: ignore[no-untyped-def]
    """Every message that arrives on `subscription` within `seconds`."""
    items, deadline = [], time.monotonic() + seconds
    while time.monotonic() < deadline:
        item = subscription.recv(timeout=0.05)
        if item is not None:
            items.append(item.message)
    return items
