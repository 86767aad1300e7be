"""The agent at the camera's frame rate: the twin rendering 224 x 224 at 30 fps in one process,
the agent in another, over Zenoh on loopback (`ease sim --no-record`, as the target asks; and the
full `ease sim` with its recorder and Rerun log beside it). Achieved rate, camera frames
skipped, and frame-to-command latency (capture stamp to the command's publication) p50/p99,
against the camera's 33.3 ms frame interval. Target: 30 fps with at most 1 % of frames skipped
and p99 under 33 ms.

    .venv/bin/python benchmarks/bench_agent.py [--quick] [--duration 30]

Writes benchmarks/results/agent.json (not with --quick).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile

import torch
from common import figure, finish

FRAME_INTERVAL_MS = 1000 / 30


def session(duration: float, threads: int, record: bool = True) -> dict[str, object]:
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "ease_cli.main", "sim", "--duration", str(duration), "--json",
                   "--out", out, "--threads", str(threads), *([] if record else ["--no-record"])]
        done = subprocess.run(command, capture_output=True, text=True, timeout=duration + 300)
    if done.returncode != 0:
        sys.exit(f"ease sim failed: {done.stderr[-2000:]}")
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    camera_frames = max(1, summary["camera_frames"])
    return {
        "duration_s": duration,
        "achieved_fps": summary["fps"],
        "target_fps": 30.0,
        "fps_ratio": round(summary["fps"] / 30.0, 3),
        "camera_frames": summary["camera_frames"],
        "camera_fps": round(summary["camera_frames"] / duration, 2),
        "frames_processed": summary["frames"],
        "skipped_frames": summary["skipped_frames"],
        "skipped_share": round(summary["skipped_frames"] / camera_frames, 3),
        "latency_ms": summary["latency_ms"],
        "baseline_frame_interval_ms": round(FRAME_INTERVAL_MS, 1),
        "p99_ratio_to_frame_interval": round(summary["latency_ms"]["p99"] / FRAME_INTERVAL_MS, 2),
        "met": summary["fps"] >= 29.7 and summary["skipped_frames"] <= 0.01 * camera_frames
        and summary["latency_ms"]["p99"] < FRAME_INTERVAL_MS,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--duration", type=float, default=30.0)
    args = parser.parse_args()
    duration = 8.0 if args.quick else args.duration
    # One agent thread is `ease sim`'s default (the twin renders on the same two cores); two is
    # torch's default here, measured alongside for comparison.
    # The headline is the twin and the agent alone; the full session adds the recorder and the
    # Rerun log (about a fifth of a core between them here).
    details = {"twin_and_agent_threads_1": session(duration, 1, record=False)}
    details |= {f"agent_threads_{threads}": session(duration, threads) for threads in (1, 2)}
    shipped = details["twin_and_agent_threads_1"]
    latency = shipped["latency_ms"]
    assert isinstance(latency, dict)
    headline = figure(latency["p99"], round(FRAME_INTERVAL_MS, 1),
                      "ms, p99 capture-to-command latency (baseline: the camera's frame interval)", 1.0,
                      higher_is_better=False, achieved_fps=shipped["achieved_fps"],
                      skipped_share=shipped["skipped_share"], p50_ms=latency["p50"])
    headline["met"] = shipped["met"]  # the target is all three: 30 fps, <= 1 % skipped, p99 < 33 ms
    finish("agent", {"agent": headline, "details": details}, quick=args.quick, torch=torch.__version__)


if __name__ == "__main__":
    main()
