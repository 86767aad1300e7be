"""Perception step against the bare encoder: per-frame latency (median, p99) of the whole
`Perception.step` (encode, predict, learn, attention, boundary, summary) and of the encoder's
forward pass alone, on the same twin frames with the same torch threads, at 224 x 224, on one
and on two threads, and with the agent's ONNX Runtime encoder on one thread, learning (as in
training) and not (as the shipped agent runs it: no gradients on the frame path); and that
encoder against torch's; and the ImageNet EfficientNet-Lite0 encoder against B0, with each backend
on one thread; and the focus's colour model (`control/appearance.py`) against the agent's step.
Target: the step within 1.3x the bare encoder.

    .venv/bin/python benchmarks/bench_perception.py [--quick]

Writes benchmarks/results/perception.json (not with --quick).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from common import figure, finish, twin_frames

from ease_agent.control.appearance import AppearanceConfig, AppearanceModel
from ease_agent.perception.encoder import LITE0, EncoderConfig, FeatureEncoder
from ease_agent.perception.pipeline import Perception, PerceptionConfig

TARGET_RATIO = 1.3


def latencies_ms(function, frames: list[np.ndarray]) -> list[float]:  # type: ignore[no-untyped-def]
    out = []
    for frame in frames:
        started = time.perf_counter()
        function(frame)
        out.append((time.perf_counter() - started) * 1e3)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    frames = twin_frames(40 if args.quick else 150, scenario="urban")
    encoders: dict[tuple[str, int], list[float]] = {}
    record: dict[str, object] = {}
    for backend, threads, learn in (("torch", 1, True), ("torch", 2, True), ("onnxruntime", 1, True),
                                    ("onnxruntime", 1, False)):
        torch.set_num_threads(threads)
        perception = Perception(PerceptionConfig(encoder=EncoderConfig(backend=backend), learn=learn))
        perception.calibrate(frames[:32])
        for frame in frames[:5]:  # warm up both paths
            perception.step(frame)
            perception.encoder.encode(frame)
        # Interleave the two in rounds so machine load falls on both alike.
        step_ms, encoder_ms = [], []
        for start in range(0, len(frames), 10):
            chunk = frames[start:start + 10]
            step_ms += latencies_ms(perception.step, chunk)
            encoder_ms += latencies_ms(perception.encoder.encode, chunk)
        step_p50, encoder_p50 = float(np.median(step_ms)), float(np.median(encoder_ms))
        name = f"perception_step_{threads}_thread{'s' if threads > 1 else ''}"
        name = name if backend == "torch" else f"{name}_{backend}"
        name = name if learn else f"{name}_agent"
        record[name] = figure(
            step_p50, encoder_p50, f"ms per frame, median (baseline: the bare encoder pass, {backend}"
            f"{'' if learn else '; no learning, as the agent runs'})",
            TARGET_RATIO, higher_is_better=False, p99=float(np.percentile(step_ms, 99)),
            baseline_p99=float(np.percentile(encoder_ms, 99)), frames=len(step_ms))
        encoders[(backend, threads)] = encoder_ms
    # The focus's colour model runs beside the agent's step on every frame: its cost against that step.
    colours = AppearanceModel(7, 7, AppearanceConfig(warmup=0))

    def weigh(frame: np.ndarray) -> None:
        colours.see(frame)
        colours.weights()
        colours.learn((3, 3))

    agent_step_ms = record["perception_step_1_thread_onnxruntime_agent"]["value"]  # type: ignore[index]
    colour_ms = latencies_ms(weigh, frames)
    record["appearance_model_per_frame"] = figure(
        float(np.median(colour_ms)), float(agent_step_ms),
        "ms per frame, median, the colour model's see + weights + learn (baseline: the agent's perception "
        "step, ONNX Runtime, one thread)", 0.1, higher_is_better=False,
        p99=float(np.percentile(colour_ms, 99)))
    # What the agent's default backend buys: ONNX Runtime's encoder against torch's, one thread.
    onnx_ms = float(np.median(encoders[("onnxruntime", 1)]))
    torch_ms = float(np.median(encoders[("torch", 1)]))
    record["encoder_onnxruntime_1_thread"] = figure(
        onnx_ms, torch_ms, "ms per encoder forward pass, median, ONNX Runtime (baseline: torch), one thread",
        1.0, higher_is_better=False)
    # The ImageNet encoder that can be had here (Lite0: no squeeze-and-excitation, ReLU6) against
    # B0, the same backend and thread, interleaved in rounds.
    torch.set_num_threads(1)
    for backend in ("torch", "onnxruntime"):
        lite0 = FeatureEncoder(EncoderConfig(weights="imagenet", architecture=LITE0, backend=backend))
        b0 = FeatureEncoder(EncoderConfig(backend=backend))
        for frame in frames[:5]:
            lite0.encode(frame)
            b0.encode(frame)
        lite0_ms, b0_ms = [], []
        for start in range(0, len(frames), 10):
            lite0_ms += latencies_ms(lite0.encode, frames[start:start + 10])
            b0_ms += latencies_ms(b0.encode, frames[start:start + 10])
        record[f"encoder_lite0_{backend}_1_thread"] = figure(
            float(np.median(lite0_ms)), float(np.median(b0_ms)),
            f"ms per encoder forward pass, median, EfficientNet-Lite0 (baseline: B0), {backend}, one thread",
            1.0, higher_is_better=False, p99=float(np.percentile(lite0_ms, 99)),
            baseline_p99=float(np.percentile(b0_ms, 99)))
    finish("perception", record, quick=args.quick, torch=torch.__version__)


if __name__ == "__main__":
    main()
