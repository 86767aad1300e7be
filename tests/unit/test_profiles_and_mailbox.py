"""Session profiles stay on loopback; the mailbox keeps the newest sample and times out."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import pytest

from firmware_bridge.bus.mailbox import Mailbox, RawSample
from firmware_bridge.bus.profiles import (
    PORT_ENV,
    Credentials,
    ProfileError,
    SessionProfile,
    free_port,
    profile_by_name,
)


@pytest.mark.parametrize("rendezvous", [True, False])
def test_local_profile_never_leaves_loopback(rendezvous: bool) -> None:
    config = SessionProfile(rendezvous_port=17001).zenoh_config(rendezvous=rendezvous)
    assert json.loads(config.get_json("mode")) == "peer"
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    endpoints = json.loads(config.get_json("listen/endpoints")) + json.loads(
        config.get_json("connect/endpoints")
    )
    assert endpoints and all(e.startswith("tcp/127.0.0.1:") for e in endpoints)
    if rendezvous:
        assert json.loads(config.get_json("listen/endpoints")) == ["tcp/127.0.0.1:17001"]
    else:
        assert json.loads(config.get_json("connect/endpoints")) == ["tcp/127.0.0.1:17001"]


def test_lease_can_be_shortened_so_frozen_peers_are_noticed_sooner() -> None:
    config = SessionProfile(lease_ms=2000).zenoh_config(rendezvous=False)
    assert json.loads(config.get_json("transport/link/tx/lease")) == 2000


def test_port_comes_from_argument_then_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(PORT_ENV, "17123")
    assert profile_by_name("local").rendezvous_port == 17123
    assert profile_by_name("local", port=17200).rendezvous_port == 17200


def test_robot_profile_needs_its_router_and_identity_and_unknown_is_named(tmp_path) -> None:
    with pytest.raises(ProfileError, match="needs the robot's router and this node's identity"):
        profile_by_name("robot")
    with pytest.raises(ProfileError, match="is not tls/HOST:PORT"):
        profile_by_name("robot", router="udp/1.2.3.4:5", credentials=Credentials("agent"))
    password = tmp_path / "agent.password"
    password.write_text("s3cret\n")
    robot = profile_by_name("robot", router="tcp/127.0.0.1:7448", credentials=Credentials("agent",
                            password_file=password))
    config = json.loads(robot.zenoh_config(rendezvous=False).get_json("transport/auth/usrpwd"))
    assert config["user"] == "agent" and config["password"] == "s3cret"  # trimmed, from the file
    assert json.loads(robot.zenoh_config(rendezvous=False).get_json("mode")) == "client"
    assert json.loads(robot.zenoh_config(rendezvous=False).get_json("scouting/multicast/enabled")) is False
    with pytest.raises(ProfileError, match="unknown profile 'lab'"):
        profile_by_name("lab")
    with pytest.raises(ProfileError, match="not a TCP port"):
        profile_by_name("local", port=70000)


def test_free_ports_differ_between_calls_often_enough_for_parallel_runs() -> None:
    assert len({free_port() for _ in range(5)}) >= 2


def _sample(i: int) -> RawSample:
    return RawSample("k", bytes([i]), i)


def test_newest_only_mailbox_keeps_the_last_and_counts_the_rest() -> None:
    box = Mailbox(1)
    for i in range(5):
        box.put(_sample(i))
    got = box.get(timeout=0)
    assert got is not None and got.payload == bytes([4])
    assert box.dropped == 4
    assert box.get(timeout=0) is None


def test_bounded_mailbox_drops_the_oldest() -> None:
    box = Mailbox(3)
    for i in range(5):
        box.put(_sample(i))
    assert [box.get(0).payload[0] for _ in range(3)] == [2, 3, 4]  # type: ignore[union-attr]
    assert box.dropped == 2


def test_get_times_out_and_close_wakes_a_waiter() -> None:
    box = Mailbox(1)
    start = time.monotonic()
    assert box.get(timeout=0.05) is None
    assert time.monotonic() - start >= 0.05
    results: list[object] = []
    waiter = threading.Thread(target=lambda: results.append(box.get()))
    waiter.start()
    box.close()
    waiter.join(5)
    assert not waiter.is_alive() and results == [None]


def test_mailbox_refuses_zero_capacity() -> None:
    with pytest.raises(ValueError):
        Mailbox(0)


def test_mailbox_hands_every_sample_over_once_across_threads_in_order() -> None:
    """A producer thread racing the consumer: nothing lost, duplicated or reordered while the
    queue has room, and a consumer blocked on the signal wakes for each burst."""
    box = Mailbox(10_000)
    count = 5_000

    def produce() -> None:
        for i in range(count):
            box.put(RawSample("k", i.to_bytes(4, "little"), i))
            if i % 500 == 0:
                time.sleep(0.002)  # let the consumer drain and block on the signal again

    producer = threading.Thread(target=produce)
    producer.start()
    got = []
    while len(got) < count and (sample := box.get(timeout=5.0)) is not None:
        got.append(sample.received_ns)
    producer.join(5)
    assert got == list(range(count)) and box.dropped == 0


def test_a_sample_put_while_the_consumer_waits_wakes_it_before_its_timeout() -> None:
    box = Mailbox(1)
    threading.Timer(0.05, lambda: box.put(RawSample("k", b"x", 1))).start()
    start = time.monotonic()
    sample = box.get(timeout=5.0)
    assert sample is not None and sample.payload == b"x"
    assert time.monotonic() - start < 4.0


def test_every_session_gives_the_command_priorities_room_for_a_burst() -> None:
    """Two batches (Zenoh's default) let a burst of express commands behind a camera frame lose
    its third command under DROP; every profile and the router size those queues up."""
    from firmware_bridge.bus.qos import COMMAND_QUEUE_BATCHES
    from firmware_bridge.bus.router import RouterConfig

    configs = [SessionProfile().zenoh_config(rendezvous=True),
               SessionProfile().zenoh_config(rendezvous=False),
               RouterConfig(listen=("tcp/127.0.0.1:7449",), users_file=Path("users.txt")).zenoh_config()]
    for config in configs:
        sizes = json.loads(config.get_json("transport/link/tx/queue/size"))
        for priority, batches in COMMAND_QUEUE_BATCHES.items():
            assert sizes[priority.value] == batches >= 4
