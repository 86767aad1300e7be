"""`ease replay FILE`: a recording back onto the bus with its original timing."""

from __future__ import annotations

import argparse
import json
import threading
from pathlib import Path

from ease_cli.options import BusOptions, UsageError, parse_topics


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, help="an MCAP recording (from `ease record`)")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed (2 = twice as fast)")
    parser.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    parser.add_argument("--topics", type=parse_topics, metavar="A,B", help="replay only these (default: all)")
    parser.add_argument("--start", type=float, default=0.0, metavar="S",
                        help="skip the recording's first S seconds")
    parser.add_argument("--json", action="store_true", help="print what was published as JSON")


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    from firmware_bridge.bus.node import Node
    from firmware_bridge.record.mcap_file import RecordingError
    from firmware_bridge.record.replay import ReplayConfig, Replayer

    try:
        config = ReplayConfig(args.file, rate=args.rate, loop=args.loop, topics=args.topics,
                              start_s=args.start)
        with Node("replay", robot=bus.robot, profile=bus.session_profile()) as node:
            replayer = Replayer(node, config)
            print(f"ready: replaying {args.file} at {args.rate:g}x; Ctrl-C stops", flush=True)
            try:
                stats = replayer.run(threading.Event())
            except KeyboardInterrupt:
                stats = replayer.stats
    except RecordingError as exc:  # ReplayError too: missing, unfinished, damaged, nothing to play
        raise UsageError(str(exc)) from None
    summary = {"published": stats.published, "rejected": stats.rejected, "passes": stats.passes}
    print(json.dumps(summary) if args.json else
          f"published {stats.published} messages ({stats.rejected} rejected) in {stats.passes} passes",
          flush=True)
    return 0
