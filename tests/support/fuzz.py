"""Hypothesis strategies for bad bus payloads, shared by the tests that fuzz real subscribers:
random bytes, truncated and oversized payloads, another topic's payload (a wrong schema), and
non-finite numbers. Each strategy yields (topic, payload) for the given topics."""

from __future__ import annotations

import json

from hypothesis import strategies as st
from samples import sample_messages

from firmware_bridge.bus.errors import InvalidMessageError
from firmware_bridge.bus.topics import Topic, all_specs, spec

SAMPLES = sample_messages()
OTHER_TOPICS = [s.topic for s in all_specs() if s.encoding == "json"]


def _limit(topic: Topic) -> int:
    return spec(topic).max_bytes or spec(topic).message.MAX_BYTES


def _non_finite(topic: Topic, draw: st.DrawFn) -> bytes:
    """The topic's valid JSON with one number written as NaN, Infinity or an overflowing literal."""
    text = spec(topic).encode(SAMPLES[topic]).decode()
    document = json.loads(text)
    numbers = [k for k, v in document.items() if isinstance(v, float | int) and not isinstance(v, bool)]
    if not numbers:
        return text.encode()[:-1]  # nothing numeric: truncate instead
    key = draw(st.sampled_from(sorted(numbers)))
    literal = draw(st.sampled_from(["NaN", "Infinity", "-Infinity", "1e999"]))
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
        other = draw(st.sampled_from([t for t in OTHER_TOPICS if t != topic]))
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
