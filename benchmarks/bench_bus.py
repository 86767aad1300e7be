"""Bus overhead: a 224x224 camera frame through the project's publisher, message encoding and
newest-only subscriber, against a plain Zenoh put/subscribe of the same bytes, between two
processes on loopback at 30 fps.

The two paths run at the same time in the same two processes, frame for frame (the publisher
alternates a plain put on one robot's key and a project publish on another's), so the shared,
noisy machine loads both alike: back-to-back runs on this machine differed by 2x on their own.
Reports frame-to-consumer latency (p50, p99) of both and the ratio of the medians (target 1.2x).

    .venv/bin/python benchmarks/bench_bus.py [--frames 600] [--quick]

Writes benchmarks/results/bus.json (not with --quick).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import zenoh
from common import finish

from firmware_bridge.bus.messages import RawImage
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.profiles import SessionProfile, free_port
from firmware_bridge.bus.topics import Topic, spec

SIZE = (224, 224, 3)
FPS = 30.0
TARGET_RATIO = 1.2
PROJECT_ROBOT, PLAIN_ROBOT = "bench_project", "bench_plain"
CAMERA = spec(Topic.CAMERA_COLOR)


def publish(port: int, frames: int) -> None:
    profile = SessionProfile(rendezvous_port=port)
    with Node("bench_pub", robot=PROJECT_ROBOT, profile=profile) as node:
        project = node.publisher(Topic.CAMERA_COLOR)
        plain = node.session.declare_publisher(
            CAMERA.key(PLAIN_ROBOT), congestion_control=zenoh.CongestionControl.DROP,
            priority=CAMERA.qos.priority.to_zenoh())
        time.sleep(1.0)  # let the subscriber's interest reach us
        period = 1.0 / FPS
        tick = time.monotonic()
        for i in range(frames):
            pixels = np.full(SIZE, i % 256, dtype=np.uint8)
            # Plain: the same pixels, the same copy out of numpy; the stamp in the first 8 bytes.
            payload = bytearray(pixels.tobytes())
            payload[:8] = struct.pack("<q", time.time_ns())
            plain.put(bytes(payload))
            time.sleep(period / 2)
            project.publish(RawImage.from_array(pixels))
            tick += period
            time.sleep(max(0.0, tick - time.monotonic()))
        plain.undeclare()


def subscribe(port: int, frames: int, baseline: str) -> None:
    profile = SessionProfile(rendezvous_port=port)
    plain_ms: list[float] = []
    project_ms: list[float] = []
    wanted = frames - 10  # a few may go before both sides have met

    def record_plain(sample: zenoh.Sample) -> None:
        payload = sample.payload.to_bytes()
        plain_ms.append((time.time_ns() - struct.unpack_from("<q", payload)[0]) / 1e6)

    with Node("bench_sub", robot=PROJECT_ROBOT, profile=profile) as node:
        if baseline == "callback":  # bytes straight out of Zenoh's callback: no thread hand-over
            node.session.declare_subscriber(CAMERA.key(PLAIN_ROBOT), record_plain)
        else:  # Zenoh's own RingChannel(1), received in a consumer thread like ours
            ring = node.session.declare_subscriber(CAMERA.key(PLAIN_ROBOT),
                                                   zenoh.handlers.RingChannel(1))

            def consume() -> None:
                while len(plain_ms) < wanted:
                    record_plain(ring.recv())

            threading.Thread(target=consume, daemon=True).start()
        frames_in = node.subscribe(Topic.CAMERA_COLOR, newest_only=True)
        print("ready", flush=True)
        deadline = time.monotonic() + frames / FPS + 30
        while len(project_ms) < wanted and time.monotonic() < deadline:
            item = frames_in.recv(timeout=1.0)
            if item is not None:
                project_ms.append((time.time_ns() - item.message.header.stamp_ns) / 1e6)
            elif project_ms:
                break
    print(json.dumps({"plain": plain_ms, "project": project_ms}), flush=True)


def measure(frames: int, baseline: str) -> dict[str, list[float]]:
    port = free_port()
    me = [sys.executable, __file__, "--port", str(port), "--frames", str(frames),
          "--baseline", baseline]
    subscriber = subprocess.Popen([*me, "--role", "sub"], stdout=subprocess.PIPE, text=True)
    assert subscriber.stdout is not None
    if subscriber.stdout.readline().strip() != "ready":
        raise SystemExit("benchmark subscriber failed to start")
    subprocess.run([*me, "--role", "pub"], check=True, timeout=frames / FPS + 60)
    out, _ = subscriber.communicate(timeout=60)
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--role", choices=["pub", "sub"], help=argparse.SUPPRESS)
    parser.add_argument("--port", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--quick", action="store_true", help="90 frames, results not written")
    parser.add_argument("--baseline", choices=["callback", "ring"], default="callback",
                        help="plain path: Zenoh callback (default) or RingChannel(1) + a consumer thread")
    args = parser.parse_args()
    if args.role == "pub":
        return publish(args.port, args.frames)
    if args.role == "sub":
        return subscribe(args.port, args.frames, args.baseline)
    frames = 90 if args.quick else args.frames
    latencies = measure(frames, args.baseline)
    summary = {
        path: {"p50_ms": float(np.median(v)), "p99_ms": float(np.percentile(v, 99)), "frames": len(v)}
        for path, v in latencies.items()
    }
    ratio = summary["project"]["p50_ms"] / summary["plain"]["p50_ms"]
    record = {
        "bus": {
            "value": summary["project"]["p50_ms"],
            "baseline": summary["plain"]["p50_ms"],
            "ratio": ratio,
            "unit": "ms, p50 frame-to-consumer latency, 224x224 rgb8 at 30 fps",
            "baseline_kind": f"plain Zenoh put/subscribe ({args.baseline})",
            "target": TARGET_RATIO,
            "met": ratio <= TARGET_RATIO,
        },
        "details": summary,
    }
    finish("bus" if args.baseline == "callback" else "bus_ring", record, quick=args.quick,
           **{"eclipse-zenoh": importlib.metadata.version("eclipse-zenoh")})


if __name__ == "__main__":
    main()
