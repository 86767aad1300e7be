"""Driver timing against the emulated firmware, with the drivers as their own processes:

- watchdog stop latency: from the last velocity command published to the first zero Base
  Control the (virtual) Kobuki receives, against the configured 0.5 s watchdog;
- joint-state rate: arm joint states published per second, against the configured 100 Hz.

    .venv/bin/python benchmarks/bench_drivers.py [--quick]

Writes benchmarks/results/drivers.json (not with --quick).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import finish

from emulators.virtual_dynamixel import LOCOBOT_WX250S_SERVOS, VirtualDynamixelBus
from emulators.virtual_kobuki import VirtualKobuki, VirtualKobukiConfig
from firmware_bridge.bus.messages import LinkState, VelocityCommand
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.profiles import SessionProfile, free_port
from firmware_bridge.bus.topics import Topic

WATCHDOG_S = 0.5
JOINT_RATE_HZ = 100.0


def _driver(name: str, config: Path, port: int) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "drivers.locobot.run", name, "--config", str(config),
                             "--port", str(port), "--log-level", "warning"])


def watchdog_latencies(folder: Path, trials: int) -> list[float]:
    port = free_port()
    with VirtualKobuki(VirtualKobukiConfig(link=folder / "kobuki")) as robot:
        config = folder / "base.toml"
        config.write_text(f'[base]\nport = "{robot.path}"\n[base.limits]\nwatchdog_s = {WATCHDOG_S}\n')
        process = _driver("base", config, port)
        latencies = []
        try:
            with Node("bench_operator", profile=SessionProfile(rendezvous_port=port)) as node:
                status = node.subscribe(Topic.BASE_STATUS, newest_only=True)
                while (item := status.recv(timeout=30)) is None or item.message.link is not LinkState.ALIVE:
                    pass
                commands = node.publisher(Topic.BASE_CMD_VEL)
                for _ in range(trials):
                    for _ in range(30):  # 1.5 s of commands at 20 Hz
                        commands.publish(VelocityCommand(linear_x=0.2, angular_z=0.0))
                        last = time.monotonic()
                        time.sleep(0.05)
                    time.sleep(WATCHDOG_S + 0.5)
                    stop = next(t for t, c in robot.state.base_control_log if t > last and c.speed == 0)
                    latencies.append(stop - last)
        finally:
            process.terminate()
            process.wait(20)
    return latencies


def joint_state_rate(folder: Path, seconds: float) -> float:
    port = free_port()
    with VirtualDynamixelBus(LOCOBOT_WX250S_SERVOS, link=folder / "ttyDXL") as servos:
        config = folder / "arm.toml"
        config.write_text(f'[arm]\nport = "{servos.path}"\nrate_hz = {JOINT_RATE_HZ}\n')
        process = _driver("arm", config, port)
        try:
            with Node("bench_listener", profile=SessionProfile(rendezvous_port=port)) as node:
                states = node.subscribe(Topic.ARM_JOINT_STATES, capacity=4096)
                if states.recv(timeout=60) is None:
                    raise SystemExit("the arm driver did not start")
                time.sleep(1.0)  # settle
                while states.recv(timeout=0) is not None:
                    pass
                started, count = time.monotonic(), 0
                while time.monotonic() - started < seconds:
                    if states.recv(timeout=0.5) is not None:
                        count += 1
                return count / (time.monotonic() - started)
        finally:
            process.terminate()
            process.wait(20)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        latencies = watchdog_latencies(Path(folder), 2 if args.quick else 8)
        rate = joint_state_rate(Path(folder), 2.0 if args.quick else 10.0)
    median = statistics.median(latencies)
    record = {
        "watchdog_stop_latency": {
            "value": median, "baseline": WATCHDOG_S, "ratio": median / WATCHDOG_S,
            "unit": "s from the last command to the first zero Base Control (median)",
            "target": 1.1, "met": median / WATCHDOG_S <= 1.1,
            "max": max(latencies), "trials": len(latencies)},
        "joint_state_rate": {
            "value": rate, "baseline": JOINT_RATE_HZ, "ratio": rate / JOINT_RATE_HZ,
            "unit": "joint-state messages per second", "target": 0.95, "met": rate / JOINT_RATE_HZ >= 0.95},
    }
    finish("drivers", record, quick=args.quick)


if __name__ == "__main__":
    main()
