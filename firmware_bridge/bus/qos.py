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
