"""Recorder throughput and memory.

1. Capacity: the MCAP writer (ZSTD, 1 MiB chunks) fed 640 x 480 x 3 raw camera frames as fast
   as it takes them, in this process: messages and MB per second, as a ratio to the live data
   rate of a 30 fps VGA camera (27.6 MB/s). Above 1 means it keeps up with room to spare.
2. Live: `ease record` (its own process) against a publisher process sending VGA frames at 30 fps
   plus every other registry topic at its nominal rate, for `--seconds`: messages lost (sent
   minus recorded), the recorder's CPU share and its resident memory over the session (start,
   peak, end, growth per minute after the first minute).

    .venv/bin/python benchmarks/bench_recorder.py [--seconds 600] [--quick]

Writes benchmarks/results/recorder.json (not with --quick).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from common import cpu_seconds, figure, finish

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "support"))
from samples import sample_messages  # noqa: E402 - the same valid messages the tests use

from firmware_bridge.bus.messages import Header, RawImage  # noqa: E402
from firmware_bridge.bus.node import Node  # noqa: E402
from firmware_bridge.bus.profiles import SessionProfile, free_port  # noqa: E402
from firmware_bridge.bus.topics import Topic, all_specs, spec  # noqa: E402
from firmware_bridge.record.mcap_file import McapFile, read_messages  # noqa: E402

VGA = (480, 640, 3)
FPS = 30.0
LIVE_MB_S = VGA[0] * VGA[1] * VGA[2] * FPS / 1e6


def camera_frames(count: int, seed: int = 0) -> list[np.ndarray]:
    """Frames like a camera's: a scene that moves, with sensor noise (so compression has work)."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:VGA[0], 0:VGA[1]]
    frames = []
    for k in range(count):
        base = ((rows + 3 * k) % 256)[..., None] * np.array([1.0, 0.6, 0.3]) + ((cols + k) % 64)[..., None]
        frames.append(np.clip(base + rng.normal(0, 4, VGA), 0, 255).astype(np.uint8))
    return frames


def capacity(frames: int) -> dict[str, float]:
    camera = spec(Topic.CAMERA_COLOR)
    payloads = [camera.encode(RawImage.from_array(f, header=Header(stamp_ns=1, seq=i)))
                for i, f in enumerate(camera_frames(min(frames, 60)))]
    with tempfile.TemporaryDirectory() as folder:
        out = McapFile(Path(folder) / "capacity.mcap", {"bench": "capacity"})
        started = time.perf_counter()
        for i in range(frames):
            payload = payloads[i % len(payloads)]
            out.write(camera, "bench/camera/color", payload, i, i, i)
        out.finish()
        seconds = time.perf_counter() - started
        size = (Path(folder) / "capacity.mcap").stat().st_size
    megabytes = sum(len(payloads[i % len(payloads)]) for i in range(frames)) / 1e6
    return {"frames": frames, "messages_per_s": round(frames / seconds, 1),
            "mb_per_s": round(megabytes / seconds, 1),
            "live_mb_per_s": round(LIVE_MB_S, 1), "ratio_to_live": round(megabytes / seconds / LIVE_MB_S, 2),
            "compression": round(megabytes * 1e6 / size, 2)}


def publish(port: int, seconds: float) -> None:
    """The publisher process: VGA at 30 fps and every other topic at its nominal rate."""
    samples = sample_messages()
    frames = camera_frames(30)
    with Node("bench_publisher", profile=SessionProfile(rendezvous_port=port)) as node:
        publishers = {s.topic: node.publisher(s.topic) for s in all_specs()}
        rates = {s.topic: (s.rate_hz or 1.0) for s in all_specs()}
        rates[Topic.CAMERA_COLOR] = FPS
        print("ready", flush=True)
        time.sleep(2.0)
        sent = dict.fromkeys(publishers, 0)
        started = time.monotonic()
        next_at = dict.fromkeys(publishers, started)
        while (now := time.monotonic()) < started + seconds:
            for topic, due in next_at.items():
                if now >= due:
                    message = (RawImage.from_array(frames[sent[topic] % len(frames)])
                               if topic == Topic.CAMERA_COLOR else samples[topic])
                    publishers[topic].publish(message)
                    sent[topic] += 1
                    next_at[topic] = due + 1.0 / rates[topic]
            time.sleep(max(0.0, min(next_at.values()) - time.monotonic()))
        elapsed = time.monotonic() - started
        print(json.dumps({"sent": {t.value: n for t, n in sent.items()}, "seconds": elapsed}), flush=True)


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


def missing_sequences(path: Path, sent: dict[str, int], at_most: int = 20) -> dict[str, list[int]]:
    """Which sequence numbers of each topic that lost messages are not in the recording (each
    publisher numbers from 0), so a loss can be placed: at the start, the end, or spread."""
    if not sent:
        return {}
    seen: dict[str, set[int]] = {t: set() for t in sent}
    for topic, _, payload in read_messages(path, [Topic(t) for t in sent]):
        seen[topic.value].add(spec(topic).decode(payload).header.seq)
    return {t: sorted(set(range(n)) - seen[t])[:at_most] for t, n in sent.items()}


def live(seconds: float) -> dict[str, object]:
    port = free_port()
    env = {**os.environ, "EASE_ZENOH_PORT": str(port), "PYTHONUNBUFFERED": "1"}
    ease = str(Path(sys.executable).parent / "ease")
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "live.mcap"
        recorder = subprocess.Popen([ease, "record", "--out", str(out), "--json", "--no-progress"], env=env,
                                    stdout=subprocess.PIPE, text=True)
        assert recorder.stdout is not None and recorder.stdout.readline().startswith("ready")
        publisher = subprocess.Popen([sys.executable, __file__, "--publisher", str(port), str(seconds)],
                                     env=env, stdout=subprocess.PIPE, text=True)
        assert publisher.stdout is not None and publisher.stdout.readline().startswith("ready")
        memory: list[tuple[float, float]] = []
        started = time.monotonic()
        cpu_start = cpu_seconds(recorder.pid)
        while publisher.poll() is None:
            memory.append((time.monotonic() - started, _rss_mb(recorder.pid)))
            time.sleep(1.0)
        sent = json.loads(publisher.stdout.read().strip().splitlines()[-1])
        time.sleep(1.0)
        cpu = cpu_seconds(recorder.pid) - cpu_start
        recorder.terminate()
        stdout, _ = recorder.communicate(timeout=60)
        recorded = json.loads(stdout.strip().splitlines()[-1])
        size = out.stat().st_size
        counts = {t: c["messages"] for t, c in recorded["topics"].items()}
        lost = {t: n - counts.get(t, 0) for t, n in sent["sent"].items() if n != counts.get(t, 0)}
        missing = missing_sequences(out, {t: sent["sent"][t] for t in lost})
    recorded_mb = sum(c["bytes"] for c in recorded["topics"].values()) / 1e6
    later = [(t, m) for t, m in memory if t >= 60] or memory[len(memory) // 2:]
    minutes = (later[-1][0] - later[0][0]) / 60 if len(later) > 1 else 0.0
    growth = (later[-1][1] - later[0][1]) / minutes if minutes > 0 else 0.0
    return {"seconds": round(sent["seconds"], 1), "messages": sum(counts.values()), "lost": lost,
            "missing_seq": missing, "dropped_or_rejected_by_recorder": {
                t: {k: c[k] for k in ("dropped", "rejected")} for t, c in recorded["topics"].items()
                if c["dropped"] or c["rejected"]},
            "recorded_mb_per_s": round(recorded_mb / sent["seconds"], 1),
            "ratio_to_live": round(recorded_mb / sent["seconds"] / LIVE_MB_S, 3),
            "recorder_cpu_share": round(cpu / sent["seconds"], 2), "file_mb": round(size / 1e6, 1),
            "memory_mb": {"start": round(memory[0][1], 1), "peak": round(max(m for _, m in memory), 1),
                          "end": round(memory[-1][1], 1), "growth_mb_per_min": round(growth, 2)},
            "memory_samples": [(round(t), round(m, 1)) for t, m in memory[:: max(1, len(memory) // 60)]]}


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--publisher":
        publish(int(sys.argv[2]), float(sys.argv[3]))
        return
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    seconds = 15.0 if args.quick else args.seconds
    writer, session = capacity(90 if args.quick else 900), live(seconds)
    headline = figure(writer["mb_per_s"], writer["live_mb_per_s"],
                      "MB/s the MCAP writer takes (baseline: a 30 fps VGA camera's data rate)", 1.0,
                      higher_is_better=True, live_lost=sum(session["lost"].values()),  # type: ignore[union-attr]
                      live_seconds=session["seconds"])
    headline["met"] = bool(headline["met"]) and headline["live_lost"] == 0  # keeps up, and loses nothing live
    finish("recorder", {"recorder": headline, "capacity": writer, "live": session}, quick=args.quick,
           mcap=importlib.metadata.version("mcap"))


if __name__ == "__main__":
    main()
