"""`ease sim`: the main job. The twin and the agent as separate processes on the bus, an episode
of a person going through several actions, the agent's Rerun log, and a summary scored against
the twin's ground truth: frames, rate, latency, events (F1 against the true action changes),
keyframes, and tracking by AD-VAT's rule."""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ease_cli import children
from ease_cli.options import (
    BusOptions,
    UsageError,
    add_scenario_options,
    add_steer_option,
    check_head_option,
    scenario_of,
)

if TYPE_CHECKING:
    from ease_agent.evaluation.session import SessionObserver
    from firmware_bridge.bus.messages import AgentStatus

START_TIMEOUT_S = 90.0  # the agent loads torch and its checkpoint; slow on a busy 2-core machine
STOP_TIMEOUT_S = 15.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ease_agent.shipped import DEFAULT_CHECKPOINT

    parser.add_argument("--duration", type=float, default=60.0, help="seconds the agent runs (60)")
    add_scenario_options(parser)
    parser.add_argument("--seed", type=int, default=0, help="the same seed, the same person and room")
    parser.add_argument("--checkpoint", type=Path, default=DEFAULT_CHECKPOINT, help="agent checkpoint")
    parser.add_argument("--out", type=Path, help="folder for the session's files (default runs/sim-TIME)")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch CPU threads of the agent (1: the twin renders on the machine too; "
                             "measured best on 2 cores, docs/control.md)")
    parser.add_argument("--no-privacy", action="store_true",
                        help="keep raw camera frames in the recording and the Rerun log "
                             "(default: keyframes only)")
    add_steer_option(parser)
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    parser.add_argument("--no-record", action="store_true",
                        help="no recorder and no Rerun log: the twin and the agent only (what the agent "
                             "benchmark measures beside the full session)")


def _python(*arguments: str) -> list[str]:
    return [sys.executable, "-m", "ease_cli.main", *arguments]


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    from ease_agent.evaluation.session import SessionObserver
    from firmware_bridge.bus.node import Node

    scenario = scenario_of(args.scenario, args.scenario_file)
    if bus.profile == "robot":
        raise UsageError("ease sim starts the twin, the agent and the recorder together on this machine: use "
                         "the local profile (on a robot each node joins with its own identity; "
                         "docs/deployment.md)")
    if args.duration <= 0:
        raise UsageError("--duration must be positive")
    check_head_option(args)
    if not args.checkpoint.is_file():
        raise UsageError(f"checkpoint {args.checkpoint} does not exist; train one with `ease train`")
    out = args.out or Path("runs") / datetime.datetime.now().strftime("sim-%Y%m%d-%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    rrd, mcap = out / "agent.rrd", out / "session.mcap"
    privacy = [] if args.no_privacy else ["--privacy"]
    bus_args = children.bus_arguments(bus)
    started: list[children.Child] = []
    say = (lambda text: print(text, file=sys.stderr, flush=True)) if args.json else print
    with Node("sim", robot=bus.robot, profile=bus.session_profile(), announce=False) as node:
        observer = SessionObserver(node)
        began = watched_until = time.monotonic()
        ended = None
        try:
            if not args.no_record:  # the recorder first, so the session is recorded from the first frame
                record_command = _python("record", "--out", str(mcap), "--no-progress", *privacy, *bus_args)
                recorder = children.spawn("recorder", record_command)
                started.append(recorder)
                recorder.wait_ready(START_TIMEOUT_S, "the recorder")
            chosen = ["--scenario-file", str(args.scenario_file)] if args.scenario_file else [
                "--scenario", args.scenario]
            # The people wait for the agent's first command: it loads torch for seconds after the
            # twin is up, and would otherwise start a scene already under way.
            twin_command = _python("twin", *chosen, "--seed", str(args.seed), "--hold-people", *bus_args)
            twin = children.spawn("twin", twin_command, ready_prefix="ease twin:")
            started.append(twin)
            twin.wait_ready(START_TIMEOUT_S, "the twin")
            agent_command = _python("agent", "--checkpoint", str(args.checkpoint),
                                    "--duration", str(args.duration), "--json", *bus_args)
            if not args.no_record:
                agent_command += ["--rerun", str(rrd)]
            if args.threads > 0:
                agent_command += ["--threads", str(args.threads)]
            if args.no_privacy:
                agent_command.append("--no-privacy")
            agent_command += ["--steer", args.steer] + (["--head"] if args.head else [])
            agent = children.spawn("agent", agent_command)
            started.append(agent)
            agent.wait_ready(START_TIMEOUT_S, "the agent")
            name = getattr(scenario, "name", scenario)
            steering = "its focus point" if args.steer == "focus" else "its policy"
            steering += ", moving the camera head" if args.head else ""
            say(f"ease sim: twin and agent running in {name} (seed {args.seed}) for {args.duration:g} s"
                f", steering by {steering}")
            began = time.monotonic()
            ended = _watch(started, agent, observer, began + args.duration + STOP_TIMEOUT_S)
            watched_until = time.monotonic()
            observer.pump(timeout=0.5)
        except KeyboardInterrupt:
            say("ease sim: interrupted; stopping")
            ended = "interrupted"
        finally:
            children.stop(list(reversed(started)), STOP_TIMEOUT_S, "ease sim")
    if len(started) < (2 if args.no_record else 3):
        raise UsageError("the session did not start")
    final, ended = _final_status(started[-1], observer, ended, watched_until - began)
    from firmware_bridge.record.mcap_file import is_finished, salvage_hint

    recorded = mcap.is_file() and is_finished(mcap)
    if not recorded and not args.no_record:
        say(f"ease sim: {salvage_hint(mcap) if mcap.is_file() else f'the recorder wrote no {mcap}'}")
    summary = observer.summary(final, None if args.no_record else rrd, mcap if recorded else None)
    summary["ended_early"] = ended
    if ended:
        say(f"ease sim: {ended}; the summary covers the session until then")
    print(json.dumps(summary) if args.json else _format(summary), flush=True)
    return 1 if ended else 0


def _watch(started: list[children.Child], agent: children.Child, observer: SessionObserver,
           deadline: float) -> str | None:
    """Score until the agent ends its run; why the session ended early, if another process died
    first (the agent holds without frames, so there is nothing left to score)."""
    while agent.process.poll() is None:
        if time.monotonic() > deadline:
            raise UsageError("the agent did not finish in time")
        for child in started:
            if child is not agent and (code := child.process.poll()) is not None:
                return f"the {child.name} died ({children.describe_exit(code)})"
        observer.pump(timeout=0.2)
    return None


def _final_status(agent: children.Child, observer: SessionObserver, ended: str | None,
                  elapsed_s: float) -> tuple[AgentStatus, str | None]:
    """The agent's final status (the JSON it prints as it stops) and why the session ended early;
    when the agent died without one, the newest status it published on the bus stands in."""
    from firmware_bridge.bus.messages import AgentStatus

    printed = next((line for line in reversed(agent.output) if line.startswith("{")), None)
    code = agent.process.returncode
    if printed is not None and code == 0:
        return AgentStatus.decode(printed.encode()), ended
    died = f"the agent died ({children.describe_exit(code)}) {elapsed_s:.1f} s into the session"
    if observer.last_status is None:
        problem = " / ".join(agent.errors[-3:]) or "no output"
        raise UsageError(f"{died}, before its first status: {problem}")
    return observer.last_status, ended or died


def _format(summary: dict[str, Any]) -> str:
    events, tracking, latency = summary["events"], summary["tracking"], summary["latency_ms"]
    files = [path for path in (summary["files"]["rrd"], summary["files"]["mcap"]) if path]
    ended = summary.get("ended_early")
    partial = [f"partial    {ended}: what follows covers the session until then"] if ended else []
    return "\n".join(partial + [
        f"frames     {summary['frames']} processed at {summary['fps']:.1f} fps, {summary['skipped_frames']} "
        "camera frames skipped",
        f"latency    capture to command p50 {latency['p50']:.0f} ms, p99 {latency['p99']:.0f} ms",
        f"events     {events['predicted']} found, {events['ground_truth']} in the ground truth, "
        f"F1 (relaxed, 15-45 frames) {events['f1_relaxed']:.2f}",
        f"keyframes  {summary['keyframes']}",
        f"tracking   AR {tracking['AR']:.1f}, AL {tracking['AL']:.0f} (AD-VAT), target in view "
        f"{100 * tracking['in_view']:.0f} % of frames",
        ("files      " + " and ".join(files) + f" (open them with `ease review {' '.join(files)}`)"
         if files else "files      none (--no-record)"),
    ])
