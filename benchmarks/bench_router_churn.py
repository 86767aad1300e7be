"""Connection churn against the robot's router: how long new authenticated sessions are locked out.

The router is started as the project starts it (`ease certs --passwords`, then `ease router
--config router.toml`: the robot profile, mutual TLS and passwords, on tls/127.0.0.1); a churn
thread opens and closes raw TCP connections against it (never a byte sent), and new client
sessions (identity `viewer`, certificate and password) are opened meanwhile, one after another.
Scenarios: `idle` (no churn), `rate` (12 connections a second throughout), `burst` (200 at once,
then sessions until one opens: the lock-out). Variants, each its own router process:

- `old`: as before this work: Zenoh listens on the tls/ endpoint itself, Zenoh's default limits
  (`[router]` gate = false, handshake_limits = false), and the client's one attempt (a plain
  `zenoh.open` of the profile's config, as `open_robot_session` did).
- `limits`: Zenoh's handshake limits (router.HANDSHAKE_LIMITS, TLS_HANDSHAKE_TIMEOUT_MS) and the
  client's retries (`open_robot_session`), no gate: what Zenoh's settings alone buy.
- `new`: the defaults now: the gate in front of Zenoh's TLS listener, the limits and the retries.

`rtt` (with --rtt, the default): the cost of the gate on the data path, a ping-pong between two
identities through an `old` and a `new` router at once, alternating, 64 B and 150 kB payloads.

    .venv/bin/python benchmarks/bench_router_churn.py [--variants old,limits,new] [--quick]

Writes benchmarks/results/router_churn.json (not with --quick). Each scenario runs in a process of
its own that starts its router before it opens any Zenoh session (no fork holds a session).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import json
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from common import finish

from firmware_bridge.bus.profiles import SessionProfile, free_port

RATE_HZ = 12.0
BURST = 200
ROUTER_EXTRA = {"old": "gate = false\nhandshake_limits = false\n", "limits": "gate = false\n", "new": ""}
SCENARIOS = ("idle", "rate", "burst")


def make_certs(folder: Path) -> None:
    command = [sys.executable, "-m", "ease_cli.main", "certs", "--out", str(folder), "--passwords"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    if done.returncode != 0:
        raise SystemExit(f"ease certs failed: {done.stderr}")


def start_router(certs: Path, variant: str, port: int) -> subprocess.Popen[str]:
    """`ease router` on tls/127.0.0.1:PORT with `router.toml`'s files and the variant's settings."""
    text = (certs / "router.toml").read_text()
    text = text.replace("tls/127.0.0.1:7448", f"tls/127.0.0.1:{port}") + ROUTER_EXTRA[variant]
    config = certs / f"router-{variant}-{port}.toml"
    config.write_text(text)
    router = subprocess.Popen([sys.executable, "-m", "ease_cli.main", "router", "--config", str(config)],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert router.stdout is not None
    line = router.stdout.readline()
    if not line.startswith("ease router: ready"):
        raise SystemExit(f"the {variant} router did not start: {line!r}")
    return router


def client_profile(certs: Path, identity: str, port: int) -> SessionProfile:
    from ease_cli.options import bus_options, load_config

    path = certs / f"{identity}.toml"
    args = argparse.Namespace(config=path, robot=None, profile=None, port=None)
    profile = bus_options(args, load_config(path)).session_profile()
    return dataclasses.replace(profile, router=f"tls/127.0.0.1:{port}")


def open_once(variant: str, profile: SessionProfile) -> dict[str, Any]:
    """One session, opened the variant's way and closed again: ok, seconds, and why not."""
    import zenoh

    from firmware_bridge.bus.profiles import ProfileError
    from firmware_bridge.bus.robot_session import open_robot_session

    started = time.monotonic()
    try:
        if variant == "old":
            session = zenoh.open(profile.zenoh_config(rendezvous=False))
        else:
            session = open_robot_session(profile)
    except (zenoh.ZError, ProfileError) as exc:
        return {"ok": False, "s": time.monotonic() - started, "error": str(exc)[:240]}
    seconds = time.monotonic() - started
    session.close()
    return {"ok": True, "s": seconds}


class Churn:
    """Raw TCP connections opened and closed at once against the router, from a thread."""

    def __init__(self, port: int) -> None:
        self.port, self.made, self.failed = port, 0, 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def one(self) -> None:
        try:
            socket.create_connection(("127.0.0.1", self.port), timeout=2.0).close()
            self.made += 1
        except OSError:
            self.failed += 1

    def burst(self, count: int) -> None:
        for _ in range(count):
            self.one()

    def start(self, rate_hz: float) -> None:
        def run() -> None:
            tick = time.monotonic()
            while not self._stop.is_set():
                self.one()
                tick += 1.0 / rate_hz
                self._stop.wait(max(0.0, tick - time.monotonic()))
        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5)


def scenario(variant: str, name: str, certs: Path, window_s: float) -> dict[str, Any]:
    port = free_port()
    router = start_router(certs, variant, port)  # before any Zenoh session of ours
    try:
        profile = client_profile(certs, "viewer", port)
        churn = Churn(port)
        opens: list[dict[str, Any]] = []
        record: dict[str, Any] = {"variant": variant, "scenario": name}
        if name == "idle":
            opens = [open_once(variant, profile) for _ in range(5)]
        elif name == "rate":
            churn.start(RATE_HZ)
            time.sleep(2.0)
            started = time.monotonic()
            while time.monotonic() - started < window_s and len(opens) < 20:
                since = time.monotonic() - started + 2.0
                opens.append({"t": since, **open_once(variant, profile)})  # t: s since the churn began
                time.sleep(max(0.5, window_s / 20 - opens[-1]["s"]))  # the whole window, for every variant
            churn.stop()
            record["churn_hz"] = RATE_HZ
        else:
            churn.burst(BURST)
            burst_end = time.monotonic()
            while time.monotonic() - burst_end < 3 * window_s:
                opens.append(open_once(variant, profile))
                if opens[-1]["ok"]:
                    break
            record["lockout_s"] = (time.monotonic() - burst_end) if opens[-1]["ok"] else None
            record["burst"] = BURST
        record.update(opens=opens, churn_made=churn.made, churn_failed=churn.failed)
        return record
    finally:
        router.kill()
        router.wait(10)


def round_trips(certs: Path, pings: int) -> dict[str, Any]:
    """Ping-pong agent -> drivers -> agent through an `old` and a `new` router, alternating."""
    ports = {variant: free_port() for variant in ("old", "new")}
    routers = [start_router(certs, variant, port) for variant, port in ports.items()]
    import zenoh

    from firmware_bridge.bus.robot_session import open_robot_session
    from firmware_bridge.bus.topics import Topic, spec

    command, odometry = spec(Topic.BASE_CMD_VEL).key("locobot"), spec(Topic.BASE_ODOMETRY).key("locobot")
    sessions: list[Any] = []
    try:
        paths = {}
        for variant, port in ports.items():
            agent = open_robot_session(client_profile(certs, "agent", port))
            drivers = open_robot_session(client_profile(certs, "drivers", port))
            sessions += [agent, drivers]
            requests = drivers.declare_subscriber(command, zenoh.handlers.FifoChannel(16))
            replier = drivers.declare_publisher(odometry)

            def echo(requests: Any = requests, replier: Any = replier) -> None:
                for sample in requests:
                    replier.put(sample.payload)

            threading.Thread(target=echo, daemon=True).start()
            replies = agent.declare_subscriber(odometry, zenoh.handlers.FifoChannel(16))
            paths[variant] = (agent.declare_publisher(command), replies)
        time.sleep(1.0)
        result: dict[str, Any] = {}
        for size, count in ((64, pings), (224 * 224 * 3, max(pings // 4, 10))):
            payload = bytes(size)
            times: dict[str, list[float]] = {variant: [] for variant in paths}
            for i in range(count + 5):
                for variant, (publisher, replies) in paths.items():
                    started = time.perf_counter()
                    publisher.put(payload)
                    if replies.recv() is not None and i >= 5:  # the first few warm the path up
                        times[variant].append((time.perf_counter() - started) * 1e3)
            result[f"{size}B"] = {v: {"p50_ms": statistics.median(t), "n": len(t),
                                      "p99_ms": sorted(t)[int(0.99 * (len(t) - 1))]}
                                  for v, t in times.items()}
        return result
    finally:
        for session in sessions:
            session.close()
        for router in routers:
            router.kill()
            router.wait(10)


def in_own_process(certs: Path, *args: str, timeout: float) -> dict[str, Any]:
    done = subprocess.run([sys.executable, __file__, "--worker", "--certs", str(certs), *args],
                          capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        raise SystemExit(f"worker {args} failed: {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def summary(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Per variant: the share of sessions that failed under churn (rate and burst), time to open."""
    out: dict[str, Any] = {}
    for variant in dict.fromkeys(r["variant"] for r in records):
        mine = {r["scenario"]: r for r in records if r["variant"] == variant}
        churned = [o for name in ("rate", "burst") if name in mine for o in mine[name]["opens"]]
        opened = sorted(o["s"] for o in churned if o["ok"])
        out[variant] = {
            "fail_share_under_churn": sum(not o["ok"] for o in churned) / len(churned) if churned else None,
            "sessions_under_churn": len(churned),
            "open_s_under_churn_p50": statistics.median(opened) if opened else None,
            "open_s_under_churn_max": opened[-1] if opened else None,
            "open_s_idle_p50": (statistics.median(o["s"] for o in mine["idle"]["opens"])
                                if "idle" in mine else None),
            "burst_lockout_s": mine["burst"]["lockout_s"] if "burst" in mine else None,
            "rate_fail_share": (sum(not o["ok"] for o in mine["rate"]["opens"]) / len(mine["rate"]["opens"])
                                if "rate" in mine else None),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--variants", default="old,limits,new", help="comma-separated: old, limits, new")
    parser.add_argument("--window", type=float, default=60.0,
                        help="seconds of sessions under the 12/s churn per variant (default 60)")
    parser.add_argument("--no-rtt", dest="rtt", action="store_false", help="skip the data-path round trips")
    parser.add_argument("--quick", action="store_true",
                        help="old and new only, a 12 s window; nothing written")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--certs", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--variant", help=argparse.SUPPRESS)
    parser.add_argument("--scenario", help=argparse.SUPPRESS)
    parser.add_argument("--pings", type=int, default=400, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        if args.scenario == "rtt":
            print(json.dumps(round_trips(args.certs, args.pings)))
        else:
            print(json.dumps(scenario(args.variant, args.scenario, args.certs, args.window)))
        return
    variants = ["old", "new"] if args.quick else [v.strip() for v in args.variants.split(",") if v.strip()]
    if unknown := set(variants) - set(ROUTER_EXTRA):
        raise SystemExit(f"unknown variant(s) {sorted(unknown)}")
    window = 12.0 if args.quick else args.window
    with tempfile.TemporaryDirectory() as folder:
        certs = Path(folder) / "certs"
        make_certs(certs)
        records = []
        for variant in variants:
            for name in SCENARIOS:
                records.append(in_own_process(certs, "--variant", variant, "--scenario", name,
                                              "--window", str(window), timeout=12 * window + 120))
                print(f"{variant} {name}: {json.dumps(records[-1])[:300]}", file=sys.stderr, flush=True)
        rtt = (in_own_process(certs, "--scenario", "rtt", "--pings", str(50 if args.quick else args.pings),
                              timeout=300) if args.rtt else None)
    table = summary(records)
    before, after = table.get("old", {}), table.get("new", {})
    value, baseline = after.get("fail_share_under_churn"), before.get("fail_share_under_churn")
    record: dict[str, Any] = {
        "router_churn": {
            "value": value, "baseline": baseline,
            "ratio": (value / baseline) if value is not None and baseline else None,
            "unit": f"share of new authenticated sessions that fail while raw TCP connections churn the "
                    f"router ({RATE_HZ:g}/s, and a burst of {BURST}); baseline: the old settings",
            "target": 0.0, "met": value == 0.0 if value is not None else None,
            "burst_lockout_s": {"old": before.get("burst_lockout_s"), "new": after.get("burst_lockout_s")},
        },
        "summary": table,
        "rtt": rtt,
        "scenarios": records,
    }
    finish("router_churn", record, quick=args.quick,
           **{"eclipse-zenoh": importlib.metadata.version("eclipse-zenoh")})


if __name__ == "__main__":
    main()
