"""Two separate processes exchange every message type over real Zenoh on loopback."""

from __future__ import annotations

import json
import time

import pytest

from firmware_bridge.bus.topics import Topic

pytestmark = pytest.mark.integration
ALL = {t.value for t in Topic}


def _received(lines: list[str]) -> list[dict]:
    return [json.loads(line) for line in lines if line.startswith("{")]


def _topics_seen(lines: list[str]) -> set[str]:
    return {r["topic"] for r in _received(lines)}


@pytest.mark.parametrize("subscriber_first", [True, False], ids=["subscriber-first", "publisher-first"])
def test_every_message_type_crosses_between_processes(spawn, subscriber_first: bool) -> None:
    def start_subscriber():
        return spawn("subscribe", "--duration", "40", "--until-all")

    def start_publisher():
        return spawn("publish", "--rate", "20", "--duration", "40")

    if subscriber_first:
        subscriber = start_subscriber()
        subscriber.wait_ready()
        time.sleep(0.5)  # the subscriber holds the rendezvous; the publisher must find it
        start_publisher().wait_ready()
    else:
        start_publisher().wait_ready()
        time.sleep(0.5)
        subscriber = start_subscriber()
        subscriber.wait_ready()
    assert subscriber.wait_lines(lambda lines: _topics_seen(lines) == ALL, timeout=30), (
        f"missing {ALL - _topics_seen(subscriber.lines)}"
    )
    records = _received(subscriber.lines)
    assert all(r["equal"] for r in records), [r for r in records if not r["equal"]]
    per_topic_seqs: dict[str, list[int]] = {}
    for record in records:
        per_topic_seqs.setdefault(record["topic"], []).append(record["seq"])
    for topic, seqs in per_topic_seqs.items():
        assert seqs == sorted(seqs), f"{topic} arrived out of order: {seqs}"


def test_robot_name_separates_two_robots_on_one_bus(spawn) -> None:
    subscriber = spawn("subscribe", "--robot", "robot_a", "--topics", "base/cmd_vel",
                       "--duration", "30")
    subscriber.wait_ready()
    spawn("publish", "--robot", "robot_b", "--topics", "base/cmd_vel", "--duration", "30").wait_ready()
    spawn("publish", "--robot", "robot_a", "--topics", "base/cmd_vel", "--duration", "30").wait_ready()
    assert subscriber.wait_lines(lambda lines: len(_received(lines)) >= 20, timeout=20)
    keys = {r["key"] for r in _received(subscriber.lines)}
    assert keys == {"robot_a/base/cmd_vel"}
