"""`ease agent`: the EASE agent against whatever publishes the topics (the robot or the twin)."""

from __future__ import annotations

import argparse
import threading
from pathlib import Path

from ease_cli.options import (
    STEERING,
    BusOptions,
    ConfigOption,
    UsageError,
    add_steer_option,
    check_head_option,
    given_fields,
)

#: Options that set a CommandFilterConfig field; their defaults are the dataclass's own.
COMMAND_FILTER_OPTIONS = (
    ConfigOption("--stale-frame-s", "stale_frame_s", float,
                 "stop commanding motion when no frame arrived for this long (s)", "CommandFilterConfig"),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ease_agent.shipped import DEFAULT_CHECKPOINT

    parser.add_argument("--checkpoint", type=Path, default=DEFAULT_CHECKPOINT,
                        help="agent checkpoint from `ease train` (default: the shipped one)")
    parser.add_argument("--duration", type=float, help="stop after this many seconds")
    parser.add_argument("--rerun", type=Path, help="write the review log (error maps, events) to this .rrd")
    parser.add_argument("--no-privacy", action="store_true",
                        help="put camera images in the Rerun log too (keyframes are always there)")
    parser.add_argument("--learn-online", action="store_true",
                        help="adapt the predictor while running, off the frame path (off on the robot)")
    parser.add_argument("--search", action="store_true",
                        help="when the target is lost, turn where the Kalman filter says it went "
                             "instead of following the policy (docs/control.md)")
    add_steer_option(parser)
    for option in COMMAND_FILTER_OPTIONS:
        option.add_to(parser)
    parser.add_argument("--threads", type=int, help="torch CPU threads")
    parser.add_argument("--encoder-backend", choices=("onnxruntime", "torch"), default="onnxruntime",
                        help="run the encoder with ONNX Runtime (default, faster on CPU) or torch")
    parser.add_argument("--json", action="store_true", help="print the final status as one JSON line")


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    from ease_agent.checkpoint import CheckpointError
    from ease_agent.control.command_filter import CommandFilterConfig
    from ease_agent.control.controller import ControllerConfig
    from ease_agent.control.head import HeadConfig
    from ease_agent.perception.onnx_encoder import EncoderBackendError
    from ease_agent.runtime.agent import AgentConfig, EaseAgent
    from firmware_bridge.bus.node import Node

    if args.stale_frame_s is not None and args.stale_frame_s <= 0:
        raise UsageError("--stale-frame-s must be positive")
    check_head_option(args)
    # The focus steering as shipped (with the camera's depth where frames come with it), or the
    # learned policy.
    steering = ControllerConfig.focus_steering if args.steer == "focus" else ControllerConfig
    controller = steering(search_when_lost=args.search, steer=args.steer,
                          head=HeadConfig() if args.head else None)
    config = AgentConfig(checkpoint=args.checkpoint, rerun=args.rerun, privacy=not args.no_privacy,
                         learn_online=args.learn_online, controller=controller,
                         command_filter=CommandFilterConfig(**given_fields(args, COMMAND_FILTER_OPTIONS)),
                         threads=args.threads, encoder_backend=args.encoder_backend)
    stop = threading.Event()
    with Node("agent", robot=bus.robot, profile=bus.session_profile()) as node:
        try:
            agent = EaseAgent(node, config)
        except (CheckpointError, EncoderBackendError) as exc:
            raise UsageError(str(exc)) from None
        head = ", moving the camera head" if args.head else ""
        print(f"ready: ease agent on {bus.robot} with {args.checkpoint.name}, steering by "
              f"{STEERING[args.steer]}{head}; Ctrl-C stops", flush=True)
        try:
            agent.run(stop, args.duration)
        except KeyboardInterrupt:
            pass
        finally:
            final = agent.close()
    if args.json:
        print(final.encode().decode(), flush=True)
    else:
        print(f"ease agent: {final.frames_processed} frames at {final.rate_hz:.1f} fps, "
              f"{final.frames_skipped} skipped, latency p50 {final.latency_p50_ms:.0f} ms "
              f"p99 {final.latency_p99_ms:.0f} ms", flush=True)
    return 0
