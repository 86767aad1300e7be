"""Protocol parsers against their link's byte rate: how many times faster than the wire
(Kobuki at 115200 baud, Dynamixel at 1 Mbit/s, both 10 bits a byte on the wire) each
streaming parser takes a realistic byte stream, fed in 64-byte reads as a serial link hands it.

    .venv/bin/python benchmarks/bench_protocols.py [--quick]

Writes benchmarks/results/protocols.json (not with --quick).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

from common import finish

from firmware_bridge.protocols import dynamixel as d
from firmware_bridge.protocols import kobuki as k
from firmware_bridge.protocols.kobuki.framing import frame, sub_payload

CHUNK = 64
#: A parser that keeps up with 10x its link leaves the CPU to everything else.
TARGET_RATIO = 10.0


def kobuki_stream(packets: int) -> bytes:
    """What the robot sends: Basic Sensor Data, Inertial, Cliff and Current, every 20 ms."""
    out = bytearray()
    for i in range(packets):
        items = [k.BasicSensorData(i * 20 & 0xFFFF, 0, 0, 0, i * 7 & 0xFFFF, i * 9 & 0xFFFF,
                                   0, 0, 0, 0, 160, 0),
                 k.Inertial(i % 3000, 10), k.CliffSensors(2000, 2000, 2000), k.Current(20, 21)]
        out += frame(b"".join(sub_payload(x.ID, x.data()) for x in items))
    return bytes(out)


def dynamixel_stream(rounds: int) -> bytes:
    """Replies to a sync read of present position from the 9 answering LoCoBot servos."""
    out = bytearray()
    for r in range(rounds):
        for servo_id in (1, 2, 4, 6, 7, 8, 9, 10, 11):
            out += d.status_packet(servo_id, 0, (2048 + r % 100).to_bytes(4, "little"))
    return bytes(out)


def parse_rate(stream: bytes, make_parser: Callable[[], object], repeats: int) -> float:
    """Best of `repeats` runs, in bytes per second."""
    best = float("inf")
    for _ in range(repeats):
        parser = make_parser()
        feed = parser.feed  # type: ignore[attr-defined]
        started = time.perf_counter()
        for offset in range(0, len(stream), CHUNK):
            feed(stream[offset : offset + CHUNK])
        best = min(best, time.perf_counter() - started)
    return len(stream) / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    scale = 1 if args.quick else 10
    cases = {
        "kobuki_parser": (kobuki_stream(500 * scale), k.Parser, 115_200 / 10),
        "dynamixel_parser": (dynamixel_stream(200 * scale), d.PacketParser, 1_000_000 / 10),
    }
    record: dict[str, object] = {}
    for name, (stream, make, link_rate) in cases.items():
        rate = parse_rate(stream, make, 3 if args.quick else 5)
        ratio = rate / link_rate
        record[name] = {"value": rate, "baseline": link_rate, "ratio": ratio,
                        "unit": "bytes/s parsed (baseline: the link's byte rate)",
                        "target": TARGET_RATIO, "met": ratio >= TARGET_RATIO}
    finish("protocols", record, quick=args.quick)


if __name__ == "__main__":
    main()
