"""`ease estop engage|release`: the operator's emergency stop.

An engagement latches in the base (driver or twin) until released. The release goes on its own
topic, which on the robot profile only the operator identity may publish; the base takes it from
the source that engaged the stop or from the operator (`--source`, "operator" by default). The
command then waits for the base's status to show the latch as asked, and says what it saw.
"""

from __future__ import annotations

import argparse
import time

from ease_cli.options import BusOptions
from firmware_bridge.bus.estop import OPERATOR_SOURCE
from firmware_bridge.bus.messages import EmergencyStop
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

#: How long to wait for a base status (they come once a second) that shows the latch.
CONFIRM_S = 3.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=("engage", "release"))
    parser.add_argument("--reason", default="", help="why (shown in the base's faults while latched)")
    parser.add_argument("--source", default=OPERATOR_SOURCE,
                        help="who engages or releases; a release by 'operator' clears every engagement")


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    engaged = args.action == "engage"
    topic = Topic.SAFETY_ESTOP if engaged else Topic.SAFETY_ESTOP_RELEASE
    with Node("operator", robot=bus.robot, profile=bus.session_profile(), announce=False) as node:
        status = node.subscribe(Topic.BASE_STATUS, capacity=16)
        publisher = node.publisher(topic)
        message = EmergencyStop(engaged=engaged, source=args.source, reason=args.reason[:256])
        deadline = time.monotonic() + CONFIRM_S
        while not publisher.matched and time.monotonic() < deadline:  # a base must hear it
            time.sleep(0.05)
        for _ in range(3):  # a single sample can be lost on a congested link
            publisher.publish(message)
            time.sleep(0.05)
        seen: bool | None = None  # the latch as the newest base status reported it
        while (item := status.recv(max(0.0, deadline - time.monotonic()))) is not None:
            seen = item.message.estop_latched
            if seen == engaged:
                print(f"emergency stop {'engaged' if engaged else 'released'}: the base reports it "
                      f"{'latched' if engaged else 'clear'}")
                return 0
    if seen is None:
        print(f"emergency stop {args.action} sent; no base status confirmed it within {CONFIRM_S:.0f} s "
              "(is a base driver or the twin running?)")
    elif not engaged:
        print(f"the base still reports the emergency stop latched: the release from {args.source!r} "
              "was refused (another source engaged it); release it as the operator "
              "(--source operator, on the operator identity)")
    else:
        print("the base does not report the emergency stop latched")
    return 1
