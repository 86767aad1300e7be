"""A bus peer run as its own process by the integration tests.

    peer.py publish   --port P [--robot R] [--topics a,b] [--rate HZ] [--duration S] [--delay S]
                      (then prints {"sent": {topic: count}})
    peer.py subscribe --port P [--robot R] [--topics a,b] [--duration S] [--until-all]
    peer.py node      --port P --name NAME      (declares a liveliness token, then waits)
    any of them with --config FILE joins the bus that config's [bus] table names (the robot
    profile: the router, an identity and its certificate or password)
    peer.py flood     --port P [--duration S] [--close-timeout S]
                      (publishes e-stops, which block when a peer is frozen, then closes and
                       prints how the close went)

`subscribe` prints one JSON line per message: topic, seq, age, and whether it equals the
sample (header aside). Everything runs in this one process, opened fresh (never forked).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from samples import sample_messages, without_header  # noqa: E402

from firmware_bridge.bus.node import Node  # noqa: E402
from firmware_bridge.bus.profiles import SessionProfile  # noqa: E402
from firmware_bridge.bus.topics import Topic  # noqa: E402


def _topics(text: str) -> list[Topic]:
    return list(Topic) if text == "all" else [Topic(t) for t in text.split(",")]


def publish(node: Node, args: argparse.Namespace) -> None:
    samples = sample_messages()
    publishers = {t: node.publisher(t) for t in _topics(args.topics)}
    print("ready", flush=True)
    if args.delay:  # wait until every topic has its subscriber (bounded by 10 x the delay), then the delay
        deadline = time.monotonic() + 10 * args.delay
        while not all(p.matched for p in publishers.values()) and time.monotonic() < deadline:
            time.sleep(0.05)
    time.sleep(args.delay)  # and some more, for the routes to every subscriber on the mesh
    sent = dict.fromkeys(publishers, 0)
    deadline = time.monotonic() + args.duration
    period = 1.0 / args.rate
    next_tick = time.monotonic()
    while time.monotonic() < deadline:
        for topic, publisher in publishers.items():
            publisher.publish(samples[topic])
            sent[topic] += 1
        next_tick += period
        time.sleep(max(0.0, next_tick - time.monotonic()))
    print(json.dumps({"sent": {t.value: n for t, n in sent.items()}}), flush=True)


def subscribe(node: Node, args: argparse.Namespace) -> None:
    samples = sample_messages()
    wanted = _topics(args.topics)
    subscriptions = {t: node.subscribe(t) for t in wanted}
    print("ready", flush=True)
    seen: set[Topic] = set()
    deadline = time.monotonic() + args.duration
    while time.monotonic() < deadline and not (args.until_all and seen == set(wanted)):
        for topic, subscription in subscriptions.items():
            item = subscription.recv(timeout=0.01)
            if item is None:
                continue
            seen.add(topic)
            print(json.dumps({
                "topic": topic.value,
                "key": item.key,
                "seq": item.message.header.seq,
                "age_s": item.age_s,
                "equal": without_header(item.message) == without_header(samples[topic]),
            }), flush=True)


def flood(node: Node, args: argparse.Namespace) -> None:
    publisher = node.publisher(Topic.SAFETY_ESTOP)
    message = sample_messages()[Topic.SAFETY_ESTOP]
    print("ready", flush=True)
    deadline = time.monotonic() + args.duration
    sent = 0
    while time.monotonic() < deadline:
        publisher.publish(message)
        sent += 1
    started = time.monotonic()
    clean = node.close(timeout=args.close_timeout)
    print(json.dumps({"sent": sent, "clean": clean, "close_s": time.monotonic() - started}),
          flush=True)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("mode", choices=["publish", "subscribe", "node", "flood"])
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--robot", default="locobot")
    parser.add_argument("--name", default="peer")
    parser.add_argument("--topics", default="all")
    parser.add_argument("--rate", type=float, default=20.0)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--delay", type=float, default=0.0)
    parser.add_argument("--until-all", action="store_true")
    parser.add_argument("--close-timeout", type=float, default=1.0)
    parser.add_argument("--config", type=Path)
    args = parser.parse_args()
    profile = SessionProfile(rendezvous_port=args.port)
    if args.config is not None:
        from ease_cli.options import bus_options, load_config

        options = argparse.Namespace(config=args.config, robot=None, profile=None, port=None)
        profile = bus_options(options, load_config(args.config)).session_profile()
    with Node(args.name, robot=args.robot, profile=profile) as node:
        if args.mode == "publish":
            publish(node, args)
        elif args.mode == "subscribe":
            subscribe(node, args)
        elif args.mode == "flood":
            flood(node, args)
        else:
            print("ready", flush=True)
            time.sleep(args.duration)


if __name__ == "__main__":
    main()
