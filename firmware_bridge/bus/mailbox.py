"""Hand-over of raw samples from Zenoh's callback thread to the consumer's thread.

Zenoh-python's channel handlers (`RingChannel`, `FifoChannel`) have no timed receive, and a
process that must notice a camera going quiet needs one. So the Zenoh callback does the least
possible (it copies the bytes into a mailbox) and the consumer waits on the mailbox with a
timeout, and decodes there: no decoding or user code ever runs in Zenoh's thread.
"""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class RawSample:
    key: str
    payload: bytes
    received_ns: int


class Mailbox:
    """A bounded queue of samples. When full, the oldest sample is dropped (and counted).

    capacity=1 is "the newest only", the semantics of Zenoh's RingChannel(1): a slow consumer
    always gets the most recent sample, never a backlog.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError("a mailbox holds at least one sample")
        self._samples: collections.deque[RawSample] = collections.deque(maxlen=capacity)
        self._ready = threading.Condition()
        self._closed = False
        self.dropped = 0

    def put(self, sample: RawSample) -> None:
        with self._ready:
            if len(self._samples) == self._samples.maxlen:
                self.dropped += 1
            self._samples.append(sample)
            self._ready.notify()

    def get(self, timeout: float | None = None) -> RawSample | None:
        """The next sample, or None when the timeout passes or the mailbox is closed."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._ready:
            while not self._samples:
                if self._closed:
                    return None
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return None
                self._ready.wait(remaining)
            return self._samples.popleft()

    def close(self) -> None:
        with self._ready:
            self._closed = True
            self._ready.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed
