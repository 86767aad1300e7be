"""The emergency stop's rule, the same in every node that honours it (base drivers, the twin,
the agent): an engagement on safety/estop latches; it is released only on safety/estop_release,
by the source that engaged it or by the operator. The robot's access control opens the release
topic to the operator identity alone, so a node that may engage (the agent, a driver) can never
release; on the peer profile, where nothing checks identities, the source rule still keeps one
node from releasing what another engaged."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

log = logging.getLogger(__name__)

#: The release source that clears every engagement (a person's, on the operator identity).
OPERATOR_SOURCE = "operator"


@dataclass
class EstopLatch:
    sources: set[str] = field(default_factory=set)  # who engaged it, while latched
    reason: str = ""
    engagements: int = 0
    releases_refused: int = 0

    @property
    def latched(self) -> bool:
        return bool(self.sources)

    def engage(self, source: str, reason: str = "") -> None:
        if not self.sources:
            self.engagements += 1
        self.sources.add(source)
        self.reason = reason or self.reason

    def release(self, source: str) -> bool:
        """Release what `source` engaged (the operator: everything). True when this release
        un-latched the stop; a release from a source that engaged nothing is refused."""
        if not self.sources:
            return False
        if source != OPERATOR_SOURCE and source not in self.sources:
            self.releases_refused += 1
            return False
        self.sources = set() if source == OPERATOR_SOURCE else self.sources - {source}
        if self.sources:
            return False
        self.reason = ""
        return True

    def describe(self) -> str:
        by = ", ".join(sorted(s or "an unnamed source" for s in self.sources))
        return f"emergency stop latched by {by}{': ' + self.reason if self.reason else ''}"


class EstopIntake:
    """Both e-stop topics of a node, fed into its latch. `take` returns True when the latch was
    released by what it took (the base then waits for a command newer than the release)."""

    def __init__(self, node: Node, latch: EstopLatch) -> None:
        self.latch = latch
        self.engagements = node.subscribe(Topic.SAFETY_ESTOP, capacity=32)
        self.releases = node.subscribe(Topic.SAFETY_ESTOP_RELEASE, capacity=32)

    def take(self) -> bool:
        released = False
        while (item := self.engagements.recv(timeout=0)) is not None:
            stop = item.message
            if stop.engaged:
                self.latch.engage(stop.source, stop.reason)
            else:
                self.latch.releases_refused += 1
                log.warning("e-stop release from %r on %s refused: releases are taken only on %s",
                            stop.source, Topic.SAFETY_ESTOP.value, Topic.SAFETY_ESTOP_RELEASE.value)
        while (item := self.releases.recv(timeout=0)) is not None:
            stop = item.message
            if stop.engaged:  # an engagement is safe whichever topic brought it
                self.latch.engage(stop.source, stop.reason)
            elif self.latch.release(stop.source):
                released = True
            elif self.latch.latched:
                log.warning("e-stop release from %r refused: only the source that engaged it (%s) "
                            "or the operator may release it", stop.source,
                            ", ".join(sorted(self.latch.sources)))
        return released

    @property
    def rejected(self) -> int:
        return self.engagements.rejected + self.releases.rejected
