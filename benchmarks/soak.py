"""Soak: the whole stack together for `--minutes` (10 by default) — the twin with its devices
emulated (`ease twin --devices`), the real drivers against them (`ease drive`), the shipped agent
and the recorder (`--privacy`, as `ease sim` records) — each its own process on one bus.

Every 10 s: the resident memory of every process (the drivers' children included). Throughout:
the agent's command rate, the camera's frame rate, the agent's processed and skipped frames
(its final status), and the recorder's loss (per topic, sequence numbers missing between the first
and the last it recorded). Memory growth is the slope of a least-squares line through each
process's samples after the first two minutes (start-up allocations and caches), in MB/min.

    .venv/bin/python benchmarks/soak.py [--minutes 10] [--quick]

Writes benchmarks/results/soak.json (not with --quick, which runs 1 minute). Not part of a plain
`ease bench` run (`ease bench --only soak` runs it).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from common import descendants, figure, finish
from tqdm import tqdm

from firmware_bridge.bus.node import Node
from firmware_bridge.bus.profiles import PORT_ENV, SessionProfile, free_port
from firmware_bridge.bus.topics import Topic, spec
from firmware_bridge.record.mcap_file import read_messages

SAMPLE_EVERY_S = 10.0
SETTLE_S = 120.0  # memory samples before this are start-up
GROWTH_TARGET_MB_MIN = 1.0  # bounded: well under a megabyte a minute per process


def _rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def _label(pid: int) -> str:
    try:
        words = (Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0"))
    except OSError:
        return str(pid)
    text = [w.decode(errors="replace") for w in words if w]
    for marker in ("ease_cli.main", "drivers.locobot.run"):
        if marker in text and text.index(marker) + 1 < len(text):
            return text[text.index(marker) + 1]
    return Path(text[1]).name if len(text) > 1 else text[0]


def growth_mb_per_min(samples: list[tuple[float, float]]) -> float:
    settled = [(t, m) for t, m in samples if t >= SETTLE_S] or samples[len(samples) // 2:]
    if len(settled) < 3:
        return 0.0
    times, memory = np.array(settled).T
    return float(np.polyfit(times / 60.0, memory, 1)[0])


def recorder_loss(path: Path) -> tuple[dict[str, int], int]:
    """Per topic, sequence numbers missing between the first and the last recorded (each topic
    has one publisher in this setup, numbering from 0); and the messages recorded."""
    seqs: dict[str, list[int]] = defaultdict(list)
    for topic, _, payload in read_messages(path):
        seqs[topic.value].append(spec(topic).decode(payload).header.seq)
    missing = {t: (max(s) - min(s) + 1) - len(set(s)) for t, s in seqs.items() if s}
    return missing, sum(len(s) for s in seqs.values())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    seconds = 60.0 if args.quick else args.minutes * 60
    port = free_port()
    env = {**os.environ, PORT_ENV: str(port), "PYTHONUNBUFFERED": "1"}
    ease = [sys.executable, "-m", "ease_cli.main"]
    with tempfile.TemporaryDirectory(prefix="ease-soak-") as folder:
        root = Path(folder)
        kobuki, dynamixel = root / "kobuki", root / "ttyDXL"
        drive_config = root / "drive.toml"
        drive_config.write_text(
            f'[base]\ntype = "kobuki"\nport = "{kobuki}"\nreconnect_period_s = 1.0\n\n'
            f'[arm]\nport = "{dynamixel}"\nmodel = "locobot_wx250s"\nlatency_timer_ms = 16.0\n')
        mcap = root / "soak.mcap"
        commands = {
            "recorder": [*ease, "record", "--out", str(mcap), "--json", "--no-progress", "--privacy"],
            "twin": [*ease, "twin", "--devices", "--kobuki-link", str(kobuki),
                     "--dynamixel-link", str(dynamixel)],
            "drivers": [*ease, "drive", "--config", str(drive_config)],
            "agent": [*ease, "agent", "--duration", str(seconds), "--json", "--threads", "1"],
        }
        processes: dict[str, subprocess.Popen[str]] = {}
        memory: dict[str, list[tuple[float, float]]] = defaultdict(list)
        with Node("soak_monitor", profile=SessionProfile(rendezvous_port=port), announce=False) as node:
            velocity = node.subscribe(Topic.BASE_CMD_VEL, capacity=4096)
            camera = node.subscribe(Topic.CAMERA_COLOR, newest_only=True)
            for name, command in commands.items():
                # Only the agent's stdout is read (its final status, at the end): the others' would
                # fill an unread pipe over a long soak and block them.
                out = subprocess.PIPE if name == "agent" else subprocess.DEVNULL
                processes[name] = subprocess.Popen(command, env=env, stdout=out, stderr=subprocess.DEVNULL,
                                                   text=True)
                time.sleep(3.0 if name != "agent" else 0.0)
            counts = {"commands": 0, "camera_first_seq": None, "camera_last_seq": None}
            started = time.monotonic()
            next_sample = started
            bar = tqdm(total=int(seconds), unit="s", desc="soak", disable=not sys.stderr.isatty())
            while processes["agent"].poll() is None and time.monotonic() < started + seconds + 120:
                while velocity.recv(0) is not None:
                    counts["commands"] += 1
                if (frame := camera.recv(timeout=0.05)) is not None:
                    seq = frame.message.header.seq
                    if counts["camera_first_seq"] is None:
                        counts["camera_first_seq"] = seq
                    counts["camera_last_seq"] = seq
                if (now := time.monotonic()) >= next_sample:
                    for name, process in processes.items():
                        # The drivers start one process per driver.
                        for pid in [process.pid, *descendants(process.pid)]:
                            if (rss := _rss_mb(pid)) is not None:
                                memory[f"{name}:{_label(pid)}"].append((now - started, rss))
                    next_sample += SAMPLE_EVERY_S
                    bar.n = min(int(now - started), int(seconds))
                    bar.refresh()
            bar.close()
            elapsed = time.monotonic() - started
        final = (processes["agent"].communicate(timeout=60)[0] or "").strip().splitlines()
        for name in ("drivers", "twin", "recorder"):
            processes[name].send_signal(signal.SIGTERM)
            try:
                processes[name].communicate(timeout=60)
            except subprocess.TimeoutExpired:
                processes[name].kill()
        agent = json.loads(final[-1]) if final and final[-1].startswith("{") else {}
        loss, recorded = recorder_loss(mcap)
    camera_frames = (counts["camera_last_seq"] or 0) - (counts["camera_first_seq"] or 0) + 1
    growth = {name: round(growth_mb_per_min(samples), 3) for name, samples in memory.items()}
    worst = max(growth.values(), default=0.0)  # shrinking is not a leak
    lost = sum(loss.values())
    record = {
        "soak_memory_growth": figure(max(0.0, worst), GROWTH_TARGET_MB_MIN,
                                     "MB/min, the fastest-growing process after the first 2 min (baseline: "
                                     "the 1 MB/min bound)", 1.0, higher_is_better=False,
                                     minutes=round(elapsed / 60, 1)),
        "soak_recorder_loss": figure(float(lost), float(recorded),
                                     "messages missing from the recording (baseline: the messages recorded)",
                                     0.0, higher_is_better=False),
        "details": {
            "seconds": round(elapsed, 1),
            "command_rate_hz": round(counts["commands"] / elapsed, 2),
            "camera_fps": round(camera_frames / elapsed, 2),
            "agent": {k: agent.get(k) for k in ("frames_in", "frames_processed", "frames_skipped",
                                                "rate_hz", "latency_p50_ms", "latency_p99_ms", "state",
                                                "interventions")},
            "recorder_missing_by_topic": loss,
            "memory_growth_mb_per_min": growth,
            "memory_mb": {name: {"start": round(s[0][1], 1), "peak": round(max(m for _, m in s), 1),
                                 "end": round(s[-1][1], 1)} for name, s in memory.items()},
            "memory_samples": {name: [(round(t), round(m, 1)) for t, m in s] for name, s in memory.items()},
        },
    }
    finish("soak", record, quick=args.quick)


if __name__ == "__main__":
    main()
