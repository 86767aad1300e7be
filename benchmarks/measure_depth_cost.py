"""What the camera's depth costs per frame: the shipped focus steering's decision with each
frame's depth (`ControllerConfig.focus_steering()`) against the same decision on the image alone
(`depth=None`, the baseline, in the same run on the same frames), and the bus's part: the twin
turning the depth into a 16UC1 message and encoding it, the agent decoding it and turning it back
into metres. Also the option that finds the person's own surface in the depth
(`DepthConfig(mode="prefer", connected=True)`, off by default) against the shipped decision.
Frames from the twin's room (seed 0, 224 x 224), rendered once beforehand; one
torch thread, as `ease sim`'s agent runs.

    .venv/bin/python benchmarks/measure_depth_cost.py [--quick] [--frames 300]

Writes benchmarks/results/depth_cost.json (not with --quick).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
import torch
from common import figure, finish

from ease_agent import checkpoint
from ease_agent.control.controller import ControllerConfig, EaseController
from ease_agent.control.target_depth import DepthConfig
from ease_agent.evaluation.policies import checkpoint_of
from firmware_bridge.bus.messages import Header, RawImage
from firmware_bridge.bus.topics import Topic, spec
from sim_twin.env import EaseTrackEnv


def twin_frames(count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """`count` colour frames with their depth, the robot turning slowly as the person walks."""
    env = EaseTrackEnv("room", depth=True)
    try:
        frame, info = env.reset(seed=0)
        frames = [(frame, info["depth"])]
        while len(frames) < count:
            frame, _, _, _, info = env.step(1 if len(frames) % 2 else 0)
            frames.append((frame, info["depth"]))
        return frames
    finally:
        env.close()


def per_frame_ms(step: Callable[[int], object], count: int) -> list[float]:
    times = []
    for index in range(count):
        started = time.perf_counter()
        step(index)
        times.append((time.perf_counter() - started) * 1e3)
    return times


def summary(times: list[float]) -> dict[str, float]:
    warm = times[10:] if len(times) > 20 else times  # torch's and ONNX Runtime's first passes
    return {"p50_ms": round(float(np.median(warm)), 3), "p99_ms": round(float(np.quantile(warm, 0.99)), 3),
            "mean_ms": round(float(np.mean(warm)), 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="40 frames, nothing written")
    parser.add_argument("--frames", type=int, default=300)
    args = parser.parse_args()
    count = 40 if args.quick else args.frames
    torch.set_num_threads(1)
    frames = twin_frames(count)
    model = checkpoint.load(checkpoint_of("ease_focus_pid"), threads=1, backend="onnxruntime")
    controllers = {"with_depth": EaseController(model, ControllerConfig.focus_steering()),
                   "image_alone": EaseController(model, ControllerConfig.focus_steering(depth=None)),
                   "surface": EaseController(model, ControllerConfig.focus_steering(
                       depth=DepthConfig(mode="prefer", connected=True)))}
    # Both are handed the depth: a controller without `ControllerConfig.depth` never reads it.
    decisions = {name: per_frame_ms(lambda i, c=controller: c.decide(frames[i][0], depth=frames[i][1]), count)
                 for name, controller in controllers.items()}
    depth_spec = spec(Topic.CAMERA_DEPTH)
    header = Header(stamp_ns=1, seq=1)
    payloads = [depth_spec.encode(RawImage.from_depth(depth, header=header)) for _, depth in frames]
    publish = per_frame_ms(lambda i: depth_spec.encode(RawImage.from_depth(frames[i][1], header=header)),
                           count)
    take = per_frame_ms(lambda i: depth_spec.decode(payloads[i]).depth_metres(), count)
    with_depth, alone = summary(decisions["with_depth"]), summary(decisions["image_alone"])
    record = {
        "frames": count,
        "decision_ms_ratio": figure(with_depth["p50_ms"], alone["p50_ms"], "ms", None, higher_is_better=False,
                                    note="p50 decision with the frame's depth / on the image alone"),
        "decision_with_depth": with_depth,
        "decision_image_alone": alone,
        "surface_ms_ratio": figure(summary(decisions["surface"])["p50_ms"], with_depth["p50_ms"], "ms", None,
                                   higher_is_better=False,
                                   note="p50 decision finding the track's depth surface / the shipped one"),
        "decision_surface": summary(decisions["surface"]),
        "twin_depth_message_encode": summary(publish),
        "agent_depth_message_decode_to_metres": summary(take),
        "depth_message_bytes": len(payloads[0]),
        "frame_interval_ms": round(1000 / 30, 1),
    }
    finish("depth_cost", record, quick=args.quick)


if __name__ == "__main__":
    main()
