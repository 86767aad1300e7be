"""The one status publisher every driver and the twin use: a status message at most once a
period (and once more, forced, on shutdown), cut to what its schema allows. The limits are read
from the message type's own field constraints, so no driver restates them."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, TypeVar

from firmware_bridge.bus.messages import BaseStatus, DriverStatus
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

STATUS_PERIOD_S = 1.0  # the registry's nominal rate for every status topic
Status = TypeVar("Status", BaseStatus, DriverStatus)


def fit_to_schema(message: Status) -> Status:
    """The message with its lists (the faults) and text fields cut to the schema's maxima: a
    driver with 70 faults still reports the first 64 rather than have its status refused."""
    changes: dict[str, Any] = {}
    for field in dataclasses.fields(message):
        schema, value = field.metadata.get("schema", {}), getattr(message, field.name)
        most = schema.get("maxLength") if isinstance(value, str) else (
            schema.get("maxItems") if isinstance(value, tuple) else None)
        if most is not None and len(value) > most:
            changes[field.name] = value[:most]
    return dataclasses.replace(message, **changes) if changes else message


class StatusPublisher:
    def __init__(self, node: Node, topic: Topic, period_s: float = STATUS_PERIOD_S) -> None:
        self._out = node.publisher(topic)
        self.period_s = period_s
        self._next = 0.0

    def publish(self, now: float, build: Callable[[], Status], force: bool = False) -> None:
        """Publish `build()` if a period has passed since the last one (or `force`). `build` is
        called only then: assembling counters every loop would be waste."""
        if now < self._next and not force:
            return
        self._next = now + self.period_s
        self._out.publish(fit_to_schema(build()))
