"""`ease record`: the bus to MCAP, until Ctrl-C, SIGTERM or `--duration`; `--salvage FILE`
recovers a recording whose writer was killed or that is damaged (skipping the damaged chunks)."""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

from ease_cli.options import BusOptions, UsageError, parse_topics

if TYPE_CHECKING:  # imported where used, so that `ease record --help` stays quick
    from firmware_bridge.record.salvage import SalvageResult


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, help="the MCAP file (default runs/rec-TIME.mcap); rotated files "
                                                  "get -0001, -0002, ... before the suffix")
    parser.add_argument("--topics", type=parse_topics, metavar="A,B",
                        help="record only these (default: every topic)")
    parser.add_argument("--privacy", action="store_true",
                        help="keep the raw camera frames out (keyframes and everything else stay)")
    parser.add_argument("--max-size", type=float, metavar="MB", help="start a new file after this many MB")
    parser.add_argument("--max-duration", type=float, metavar="S",
                        help="start a new file after this many seconds")
    parser.add_argument("--duration", type=float, help="stop after this many seconds")
    parser.add_argument("--salvage", type=Path, metavar="FILE",
                        help="recover an unfinished or damaged recording into --out (default "
                             "FILE-salvaged.mcap), report what was lost, and exit")
    parser.add_argument("--json", action="store_true", help="print the final per-topic counts as JSON")
    parser.add_argument("--no-progress", action="store_true", help="no live per-topic counts on stderr")


def _salvage(args: argparse.Namespace) -> int:
    from firmware_bridge.record.salvage import SalvageError, salvage

    out = args.out or args.salvage.with_name(f"{args.salvage.stem}-salvaged.mcap")
    try:
        result = salvage(args.salvage, out)
    except SalvageError as exc:
        raise UsageError(str(exc)) from None
    if args.json:
        print(json.dumps({"source": str(result.source), "output": str(result.output),
                          "messages": result.messages, "channels": result.channels,
                          "truncated": result.truncated, "lost": result.lost, "expected": result.expected,
                          "orphaned": result.orphaned, "damaged": [asdict(d) for d in result.damage]}))
    else:
        print("\n".join(_salvage_report(result)))
    return 0


def _salvage_report(result: SalvageResult) -> list[str]:
    """What was kept, then what was lost and where (damaged parts by byte range and log time)."""
    of = "" if result.expected is None else f" of {result.expected}"
    tail = " (the open chunk at the end was lost)" if result.truncated else ""
    lines = [f"salvaged {result.messages}{of} messages on {result.channels} channels "
             f"into {result.output}{tail}"]
    lines += [f"skipped a damaged part: {damage.describe()}" for damage in result.damage]
    if result.orphaned:
        lines.append(f"left out {result.orphaned} intact messages: their channel was defined "
                     "only in a damaged part")
    if result.damage or result.orphaned:
        lost = "an unknown number of" if result.lost is None else str(result.lost)
        lines.append(f"lost {lost} messages in {len(result.damage)} damaged part(s)"
                     + (" and the open chunk" if result.truncated else ""))
    return lines


def _warn_unfinished(folder: Path, out: Path) -> None:
    from firmware_bridge.record.mcap_file import is_finished, salvage_hint

    for path in sorted(folder.glob("*.mcap")):
        if path != out and path.stat().st_size > 0 and not is_finished(path):
            print(f"ease record: {salvage_hint(path)}", file=sys.stderr)


def _progress(recorder, started: float) -> str:  # type: ignore[no-untyped-def]
    elapsed = max(time.monotonic() - started, 1e-9)
    parts = [f"{topic.value} {s.messages} ({s.messages / elapsed:.1f}/s)"
             for topic, s in recorder.stats.items() if s.messages]
    total = sum(s.bytes for s in recorder.stats.values())
    return f"{elapsed:6.0f} s  {total / 1e6:8.1f} MB  " + ", ".join(parts)


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    if args.salvage is not None:
        return _salvage(args)
    from firmware_bridge.bus.node import Node
    from firmware_bridge.record.recorder import RecordConfig, Recorder
    from firmware_bridge.stop_signals import call_on_stop_signals
    from firmware_bridge.version import code_version

    for name in ("max_size", "max_duration", "duration"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            raise UsageError(f"--{name.replace('_', '-')} must be positive")
    out = args.out or Path("runs") / time.strftime("rec-%Y%m%d-%H%M%S.mcap")
    if out.suffix != ".mcap":
        raise UsageError(f"--out {out}: a recording is an .mcap file")
    out.parent.mkdir(parents=True, exist_ok=True)
    _warn_unfinished(out.parent, out)
    config = RecordConfig(out=out, privacy=args.privacy,
                          max_bytes=int(args.max_size * 1e6) if args.max_size else None,
                          max_seconds=args.max_duration, **({"topics": args.topics} if args.topics else {}))
    metadata = {"robot": bus.robot, "profile": bus.profile, "config": str(args.config or ""),
                "code_version": code_version(), "start_time": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    # Ctrl-C and SIGTERM only ask the loop to stop: an exception raised in the middle of a write
    # would leave the writer half-updated and the file damaged yet finished-looking.
    # (Set from a thread, not a signal handler: Event.set takes a lock the loop may hold.)
    stop = threading.Event()
    call_on_stop_signals(stop.set)
    with Node("recorder", robot=bus.robot, profile=bus.session_profile()) as node:
        recorder = Recorder(node, config, metadata)
        print(f"ready: recording {len(config.recorded_topics())} topics to {out}; Ctrl-C stops", flush=True)
        started = time.monotonic()
        shown = started
        deadline = None if args.duration is None else started + args.duration
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            recorder.pump()
            if not args.no_progress and time.monotonic() - shown >= 1.0:
                shown = time.monotonic()
                print(_progress(recorder, started), file=sys.stderr, flush=True)
        files = recorder.finish()  # a second Ctrl-C or SIGTERM now only sets the event again
    counts = recorder.counts()
    if args.json:
        print(json.dumps({"files": [str(f) for f in files], "topics": counts}), flush=True)
    else:
        total = sum(c["messages"] for c in counts.values())
        print(f"recorded {total} messages into {', '.join(str(f) for f in files)}", flush=True)
    return 0
