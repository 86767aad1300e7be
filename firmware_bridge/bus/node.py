"""The node helper every process uses to be on the bus.

    with Node("camera_driver") as node:
        frames = node.publisher(Topic.CAMERA_COLOR)
        commands = node.subscribe(Topic.BASE_CMD_VEL)                      # every message
        latest = node.subscribe(Topic.CAMERA_COLOR, newest_only=True)    # the newest only
        frames.publish(RawImage.from_array(pixels))
        got = latest.recv(timeout=0.5)   # None if nothing came: the camera stopped

Publishing stamps each message (time and a per-publisher sequence number) and validates it
against its topic; receiving decodes and validates, and a payload that breaks the contract is
counted and logged, never handed on. Closing never hangs, even when a peer does.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

import zenoh

from firmware_bridge.bus import security, topics
from firmware_bridge.bus.errors import InvalidMessageError
from firmware_bridge.bus.mailbox import Mailbox, RawSample
from firmware_bridge.bus.messages import Header, Message
from firmware_bridge.bus.profiles import SessionProfile, open_session
from firmware_bridge.bus.topics import DEFAULT_ROBOT, Topic, TopicSpec

log = logging.getLogger(__name__)

M = TypeVar("M", bound=Message)

_ZENOH_ENCODING = {
    "json": zenoh.Encoding.APPLICATION_JSON,
    "protobuf": zenoh.Encoding.APPLICATION_PROTOBUF,
}


@dataclasses.dataclass(frozen=True, slots=True)
class Received(Generic[M]):
    """A decoded message with where and when it arrived."""

    message: M
    key: str
    received_ns: int
    size: int
    payload: bytes = b""  # the bytes as they came (the recorder stores these verbatim)

    @property
    def age_s(self) -> float:
        """Seconds from the publisher's stamp to arrival (both clocks are this machine's here)."""
        return (self.received_ns - self.message.header.stamp_ns) / 1e9


class TopicPublisher:
    """Publishes one registry topic with its QoS and encoding."""

    def __init__(self, session: zenoh.Session, spec: TopicSpec, robot: str) -> None:
        self.spec = spec
        self.key = spec.key(robot)
        self._publisher = session.declare_publisher(
            self.key,
            encoding=_ZENOH_ENCODING[spec.encoding].with_schema(spec.schema_name),
            congestion_control=spec.qos.congestion.to_zenoh(),
            priority=spec.qos.priority.to_zenoh(),
            express=spec.qos.express,
        )
        self._next_seq = 0
        self._lock = threading.Lock()

    def publish(self, message: M, *, keep_header: bool = False) -> M:
        """Stamp, validate and send `message`; returns it as sent.

        Raises InvalidMessageError (and sends nothing) if it breaks the topic's contract.
        `keep_header=True` sends the message's own stamp and sequence (for replay).
        """
        if not keep_header:
            with self._lock:
                seq, self._next_seq = self._next_seq, self._next_seq + 1
            message = message.with_header(Header(stamp_ns=time.time_ns(), seq=seq))
        self._publisher.put(self.spec.encode(message))
        return message

    @property
    def matched(self) -> bool:
        """True while at least one subscriber on the bus listens to this publisher's key."""
        return bool(self._publisher.matching_status.matching)

    def publish_payload(self, payload: bytes) -> None:
        """Send already-encoded bytes after checking they decode (for replaying a recording)."""
        self.spec.decode(payload)
        self._publisher.put(payload)

    def close(self) -> None:
        try:
            self._publisher.undeclare()
        except zenoh.ZError as exc:  # the session may already be closed
            log.debug("undeclaring publisher %s: %s", self.key, exc)


class TopicSubscription(Generic[M]):
    """Messages of one topic: every one (a bounded queue) or the newest only."""

    def __init__(
        self,
        session: zenoh.Session,
        spec: TopicSpec,
        robot: str,
        *,
        newest_only: bool,
        capacity: int,
    ) -> None:
        self.spec = spec
        self.key = spec.key(robot)
        self.newest_only = newest_only
        self._mailbox = Mailbox(1 if newest_only else capacity)
        self.received = 0
        self.rejected = 0
        self.last_error: InvalidMessageError | None = None
        self._subscriber = session.declare_subscriber(self.key, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        # Runs in Zenoh's thread: copy and hand over, nothing more.
        self._mailbox.put(RawSample(str(sample.key_expr), sample.payload.to_bytes(), time.time_ns()))

    @property
    def dropped(self) -> int:
        """Samples replaced by newer ones before the consumer took them."""
        return self._mailbox.dropped

    def recv(self, timeout: float | None = None) -> Received[M] | None:
        """The next valid message, or None if none arrives in `timeout` s (or after close)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            raw = self._mailbox.get(remaining)
            if raw is None:
                return None
            try:
                message = self.spec.decode(raw.payload)
            except InvalidMessageError as exc:
                self._reject(exc)
                continue
            self.received += 1
            return Received(message, raw.key, raw.received_ns, len(raw.payload), raw.payload)  # type: ignore[arg-type]

    def __iter__(self) -> Iterator[Received[M]]:
        while (item := self.recv()) is not None:
            yield item

    def _reject(self, error: InvalidMessageError) -> None:
        self.rejected += 1
        self.last_error = error
        # Log the first few and then every hundredth, so a flood cannot drown the log.
        if self.rejected <= 3 or self.rejected % 100 == 0:
            log.warning("%s (rejected %d so far)", error, self.rejected)

    def close(self) -> None:
        self._mailbox.close()
        try:
            self._subscriber.undeclare()
        except zenoh.ZError as exc:
            log.debug("undeclaring subscriber %s: %s", self.key, exc)


class NodeWatcher:
    """Which nodes of a robot are alive, from their liveliness tokens."""

    def __init__(
        self,
        session: zenoh.Session,
        robot: str,
        on_change: Callable[[str, bool], None] | None = None,
    ) -> None:
        self._alive: set[str] = set()
        self._changed = threading.Condition()
        self._on_change = on_change
        self._subscriber = session.liveliness().declare_subscriber(
            topics.nodes_selector(robot), self._on_sample, history=True
        )

    def _on_sample(self, sample: zenoh.Sample) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._changed:
            (self._alive.add if alive else self._alive.discard)(name)
            self._changed.notify_all()
        if self._on_change is not None:
            try:
                self._on_change(name, alive)
            except Exception:  # Zenoh would print and swallow it; log it properly instead
                log.exception("node watcher callback failed")

    @property
    def alive(self) -> frozenset[str]:
        with self._changed:
            return frozenset(self._alive)

    def wait_for(self, predicate: Callable[[frozenset[str]], bool], timeout: float) -> bool:
        """Wait until `predicate(alive nodes)` holds; False if it did not within `timeout` s."""
        with self._changed:
            return self._changed.wait_for(lambda: predicate(frozenset(self._alive)), timeout)

    def close(self) -> None:
        try:
            self._subscriber.undeclare()
        except zenoh.ZError as exc:
            log.debug("undeclaring liveliness subscriber: %s", exc)


class Node:
    """One process's presence on the bus: a session, its publishers, subscriptions and token."""

    def __init__(
        self,
        name: str,
        *,
        robot: str = DEFAULT_ROBOT,
        profile: SessionProfile | None = None,
        announce: bool = True,
    ) -> None:
        self.name = name
        self.robot = topics.validate_robot_name(robot)
        self.profile = profile or SessionProfile()
        token_key = topics.node_token_key(self.robot, name)  # validate before opening
        self.session = open_session(self.profile)
        self._closables: list[TopicPublisher | TopicSubscription | NodeWatcher] = []
        self._token = self.session.liveliness().declare_token(token_key) if announce else None
        self._closed = False

    def publisher(self, topic: Topic | str) -> TopicPublisher:
        """A publisher of a registry topic. On the robot profile, AccessDenied (and nothing
        declared) when this node's identity may not publish it: the router would drop it silently."""
        spec = topics.spec(topic)
        if self.profile.identity is not None:
            security.check_publish(self.profile.identity, spec.topic)
        publisher = TopicPublisher(self.session, spec, self.robot)
        self._closables.append(publisher)
        return publisher

    def subscribe(
        self, topic: Topic | str, *, newest_only: bool = False, capacity: int = 256
    ) -> TopicSubscription:
        """Every message (up to `capacity` waiting; the oldest dropped beyond) or the newest only."""
        subscription: TopicSubscription = TopicSubscription(
            self.session, topics.spec(topic), self.robot, newest_only=newest_only, capacity=capacity
        )
        self._closables.append(subscription)
        return subscription

    def watch_nodes(self, on_change: Callable[[str, bool], None] | None = None) -> NodeWatcher:
        watcher = NodeWatcher(self.session, self.robot, on_change)
        self._closables.append(watcher)
        return watcher

    def close(self, timeout: float = 3.0) -> bool:
        """Leave the bus. Returns False if Zenoh's close had to be abandoned after `timeout` s.

        A session close can hang for many seconds when a peer is frozen; the process must still
        be able to exit, so the close runs in a daemon thread that we stop waiting for.
        """
        if self._closed:
            return True
        self._closed = True
        for closable in reversed(self._closables):
            closable.close()
        if self._token is not None:
            try:
                self._token.undeclare()
            except zenoh.ZError as exc:
                log.debug("undeclaring liveliness token: %s", exc)
        closer = threading.Thread(target=self._close_session, name=f"{self.name}-close", daemon=True)
        closer.start()
        closer.join(timeout)
        if closer.is_alive():
            log.warning("node %s: Zenoh session close still pending after %.1f s; leaving anyway",
                        self.name, timeout)
            return False
        return True

    def _close_session(self) -> None:
        try:
            self.session.close()
        except zenoh.ZError as exc:
            log.warning("node %s: closing the Zenoh session: %s", self.name, exc)

    def __enter__(self) -> Node:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
