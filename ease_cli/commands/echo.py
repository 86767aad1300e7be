"""`ease echo KEY`: print each decoded message of a topic, or its measured rate."""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import dataclass, field

from ease_cli.options import BusOptions, UsageError
from firmware_bridge.bus import topics
from firmware_bridge.bus.describe import message_as_dict
from firmware_bridge.bus.node import Node, Received


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("key", help="topic key (ROBOT/PART/SIGNAL) or name (PART/SIGNAL); see 'ease topics'")
    parser.add_argument("--count", type=int, help="exit after N messages")
    parser.add_argument("--rate", action="store_true",
                        help="print the measured message rate, bandwidth and message age each second "
                             "instead of the messages")
    parser.add_argument("--timeout", type=float,
                        help="exit with status 1 if no message arrives for this many seconds")


@dataclass
class RateWindow:
    """Statistics over the messages of the last reporting period."""

    started: float = field(default_factory=time.monotonic)
    count: int = 0
    size: int = 0
    ages_ms: list[float] = field(default_factory=list)

    def add(self, item: Received) -> None:
        self.count += 1
        self.size += item.size
        self.ages_ms.append(item.age_s * 1e3)

    def report(self) -> str:
        elapsed = max(time.monotonic() - self.started, 1e-9)
        text = (f"rate {self.count / elapsed:.2f} Hz  bandwidth {self.size / elapsed / 1e6:.3f} MB/s"
                f"  ({self.count} messages in {elapsed:.2f} s)")
        if self.ages_ms:
            text += (f"  age mean {statistics.fmean(self.ages_ms):.2f} ms"
                     f" min {min(self.ages_ms):.2f} max {max(self.ages_ms):.2f}")
        return text


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    try:
        spec = topics.resolve(args.key, bus.robot)
    except KeyError as exc:
        raise UsageError(exc.args[0]) from None
    if args.count is not None and args.count < 1:
        raise UsageError("--count must be at least 1")
    with Node("echo", robot=bus.robot, profile=bus.session_profile(), announce=False) as node:
        subscription = node.subscribe(spec.topic, newest_only=False)
        window, seen = RateWindow(), 0
        last_arrival = time.monotonic()
        try:
            while args.count is None or seen < args.count:
                item = subscription.recv(timeout=0.25)
                now = time.monotonic()
                if item is not None:
                    seen, last_arrival = seen + 1, now
                    if args.rate:
                        window.add(item)
                    else:
                        print(json.dumps(message_as_dict(item.message)), flush=True)
                if args.rate and now - window.started >= 1.0:
                    print(window.report(), flush=True)
                    window = RateWindow()
                if item is None and args.timeout is not None and now - last_arrival > args.timeout:
                    print(f"no message on {spec.key(bus.robot)} for {args.timeout:g} s",
                          file=sys.stderr)
                    return 1
        except KeyboardInterrupt:
            pass
        finally:
            if args.rate and window.count:
                print(window.report(), flush=True)
            if subscription.rejected:
                print(f"rejected {subscription.rejected} invalid message(s); last: "
                      f"{subscription.last_error}", file=sys.stderr)
    return 0
