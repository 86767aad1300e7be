"""Hypothesis strategies for bad bus payloads, shared by the tests that fuzz real subscribers:
random bytes, truncated and oversized payloads, another topic's payload (a wrong schema), and
non-finite numbers. Each strategy yields (topic, payload) for the given topics. `RawPutter` and
`put_bad_payloads` put them on the bus, as the tests of each subscribing process do."""

from __future__ import annotations

import json
import time
from collections import Counter
from collections.abc import Iterable

import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from samples import sample_messages

from firmware_bridge.bus.errors import InvalidMessageError
from firmware_bridge.bus.topics import Topic, all_specs, spec

SAMPLES = sample_messages()
OTHER_TOPICS = [s.topic for s in all_specs() if s.encoding == "json"]


def _limit(topic: Topic) -> int:
    return spec(topic).max_bytes or spec(topic).message.MAX_BYTES


def _non_finite(topic: Topic, draw: st.DrawFn) -> bytes:
    """The topic's valid JSON with one number written as NaN, Infinity, an overflowing literal or
    an integer too big for any field (321 digits once overflowed float() in three processes)."""
    text = spec(topic).encode(SAMPLES[topic]).decode()
    document = json.loads(text)
    numbers = [k for k, v in document.items() if isinstance(v, float | int) and not isinstance(v, bool)]
    if not numbers:
        return text.encode()[:-1]  # nothing numeric: truncate instead
    key = draw(st.sampled_from(sorted(numbers)))
    literal = draw(st.sampled_from(["NaN", "Infinity", "-Infinity", "1e999", "1" + "0" * 320, "-" + "9" * 40,
                                    str(2**63)]))
    return text.replace(f'"{key}":{json.dumps(document[key])}', f'"{key}":{literal}', 1).encode()


@st.composite
def bad_payload(draw: st.DrawFn, topics: list[Topic]) -> tuple[Topic, bytes]:
    topic = draw(st.sampled_from(topics))
    valid = spec(topic).encode(SAMPLES[topic])
    kind = draw(st.sampled_from(["random", "truncated", "oversized", "wrong_schema", "non_finite"]))
    if kind == "oversized" and _limit(topic) > 1 << 20:
        kind = "truncated"  # a camera frame's limit is 64 MiB: not worth building, a cut frame is the case
    if kind == "non_finite" and spec(topic).encoding != "json":
        kind = "random"
    if kind == "random":
        payload = draw(st.binary(max_size=400))
    elif kind == "truncated":
        payload = valid[:draw(st.integers(0, len(valid) - 1))]
    elif kind == "oversized":
        payload = valid + b" " * (_limit(topic) + 1 - len(valid))
    elif kind == "wrong_schema":
        # Another message type: two topics can share one (camera and arm status are both DriverStatus).
        other = draw(st.sampled_from([t for t in OTHER_TOPICS if spec(t).message is not spec(topic).message]))
        payload = spec(other).encode(SAMPLES[other])
    else:
        payload = _non_finite(topic, draw)
    return topic, payload


def refused(topic: Topic, payload: bytes) -> bool:
    """True when the topic's codec refuses the payload (what every subscriber must then do)."""
    try:
        spec(topic).decode(payload)
    except InvalidMessageError:
        return True
    return False


class RawPutter:
    """Raw Zenoh publishers on the topics' keys, past any node-side check, with BLOCK congestion
    control so that none is dropped on the way (each one must arrive to be counted)."""

    def __init__(self, node, topics: Iterable[Topic], settle_s: float = 1.0) -> None:  # type: ignore[no-untyped-def]
        self.publishers = {t: node.session.declare_publisher(spec(t).key(node.robot),
                                                             congestion_control=zenoh.CongestionControl.BLOCK)
                           for t in topics}
        #: Payloads put per topic name, of those the codec refuses.
        self.malformed: Counter[str] = Counter()
        time.sleep(settle_s)  # let the subscribers' interest reach us

    def put(self, topic: Topic, payload: bytes) -> None:
        self.publishers[topic].put(payload)

    def put_refused(self, payloads: Iterable[tuple[Topic, bytes]], pause_s: float) -> None:
        """Put payloads the codec refuses (asserted), `pause_s` apart, and count them."""
        for topic, payload in payloads:
            assert refused(topic, payload)  # the strategy only makes payloads the codec refuses
            self.put(topic, payload)
            self.malformed[topic.value] += 1
            time.sleep(pause_s)


def put_bad_payloads(putter: RawPutter, topics: list[Topic], *, examples: int, min_size: int, max_size: int,
                     pause_s: float) -> None:
    """Hypothesis draws `examples` lists of bad payloads for `topics`; each is put on the bus."""

    @settings(max_examples=examples, deadline=None, suppress_health_check=list(HealthCheck))
    @given(st.lists(bad_payload(topics), min_size=min_size, max_size=max_size))
    def put_all(payloads: list[tuple[Topic, bytes]]) -> None:
        putter.put_refused(payloads, pause_s)

    put_all()
