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

    The consumer is woken through a bare lock used as a binary semaphore (locked = nothing
    signalled) rather than a `threading.Condition`: the hand-over from Zenoh's thread took 27 us
    here against 62 us with the condition (median; benchmarks/README.md, "Bus"). The deque
    itself is thread-safe; one consumer per mailbox (close wakes one waiter); a spurious
    wake-up only loops.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError("a mailbox holds at least one sample")
        self._samples: collections.deque[RawSample] = collections.deque(maxlen=capacity)
        self._signal = threading.Lock()
        self._signal.acquire()
        self._closed = False
        self.dropped = 0

    def _wake(self) -> None:
        try:
            self._signal.release()
        except RuntimeError:  # already signalled and not yet taken: one signal is enough
            pass

    def put(self, sample: RawSample) -> None:
        if len(self._samples) == self._samples.maxlen:
            self.dropped += 1  # the append below pushes the oldest out
        self._samples.append(sample)
        self._wake()

    def get(self, timeout: float | None = None) -> RawSample | None:
        """The next sample, or None when the timeout passes or the mailbox is closed."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            try:
                return self._samples.popleft()
            except IndexError:
                pass
            if self._closed:
                return None
            if deadline is None:
                self._signal.acquire()
                continue
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not self._signal.acquire(timeout=remaining):
                try:  # a sample may have come in the last instant
                    return self._samples.popleft()
                except IndexError:
                    return None

    def close(self) -> None:
        self._closed = True
        self._wake()

    @property
    def closed(self) -> bool:
        return self._closed
