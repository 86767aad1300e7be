"""Quality of service for a topic, in our own terms, mapped to Zenoh's at the edge."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import zenoh


class Priority(enum.Enum):
    """Zenoh's priorities, highest first; each has its own queue in the transport."""

    REAL_TIME = "real_time"
    INTERACTIVE_HIGH = "interactive_high"
    INTERACTIVE_LOW = "interactive_low"
    DATA_HIGH = "data_high"
    DATA = "data"
    DATA_LOW = "data_low"
    BACKGROUND = "background"

    def to_zenoh(self) -> zenoh.Priority:
        return getattr(zenoh.Priority, self.name)


class Congestion(enum.Enum):
    #: Drop the newest sample when the queue is full: right for streams where only now matters.
    DROP = "drop"
    #: Wait for room: right for rare messages that must arrive (it can stall a put on a frozen peer).
    BLOCK = "block"

    def to_zenoh(self) -> zenoh.CongestionControl:
        return getattr(zenoh.CongestionControl, self.name)


@dataclass(frozen=True)
class QoS:
    priority: Priority = Priority.DATA
    congestion: Congestion = Congestion.DROP
    #: Send at once instead of batching: lower latency for small, urgent messages.
    express: bool = False


#: Batches in the transmit queue of each priority that carries commands (Zenoh's default is 2).
#: Express messages take a batch each; while the link is busy with a camera frame, a burst of
#: commands (at every whole second the 1 Hz ones fall due together with the 30 Hz velocity) found
#: both batches taken and the third, dropped after 1 ms under DROP: the recorder benchmark lost a
#: `pan_tilt/command` now and then, always that one (benchmarks/README.md, "Recorder").
COMMAND_QUEUE_BATCHES = {Priority.REAL_TIME: 8, Priority.INTERACTIVE_HIGH: 8}


def queue_settings() -> dict[str, str]:
    """Zenoh config entries (key path -> JSON5) that size the command priorities' queues."""
    return {f"transport/link/tx/queue/size/{priority.value}": str(batches)
            for priority, batches in COMMAND_QUEUE_BATCHES.items()}
