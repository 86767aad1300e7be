"""The one error type for messages that must not be acted on."""

from __future__ import annotations


class InvalidMessageError(ValueError):
    """A payload (or a message about to be sent) that breaks its topic's contract.

    Raised for malformed, truncated, wrong-schema or oversized payloads and for non-finite
    numbers. It names the topic and what is wrong so that a log line is enough to act on.
    """

    def __init__(self, topic: str, problem: str) -> None:
        super().__init__(f"invalid message on '{topic}': {problem}")
        self.topic = topic
        self.problem = problem


def check_size(topic: str, size: int, limit: int, what: str = "payload") -> None:
    """Refuse a payload over its limit before any work is spent on it."""
    if size > limit:
        raise InvalidMessageError(topic, f"{what} of {size} bytes exceeds the {limit}-byte limit")
