"""The bus reachable on the configured profile (the router and the certificates, with the
refusal explained as `docs/deployment.md` tabulates it), who is on it, and the clock offset
between this machine and the drivers' (from their status stamps)."""

from __future__ import annotations

import time

from drivers.doctor.findings import Finding, Verdict, failed, passed
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.options import BusOptions
from firmware_bridge.bus.profiles import ProfileError
from firmware_bridge.bus.topics import Topic

STATUS_TOPICS = (Topic.BASE_STATUS, Topic.ARM_STATUS, Topic.CAMERA_STATUS)
#: The agent takes a frame's age from its stamp: beyond this its latency figures are wrong.
CLOCK_WARN_MS = 20.0


def bus(options: BusOptions, listen_s: float = 2.5) -> list[Finding]:
    where = options.router or f"local peers on 127.0.0.1:{options.port or 7447}"
    try:
        profile = options.session_profile()
        node = Node("doctor", robot=options.robot, profile=profile, announce=False)
    except ProfileError as exc:
        return [failed("bus", str(exc), _fix_for(str(exc))),
                Finding("clock offset", Verdict.SKIP, "no bus")]
    with node:
        watcher = node.watch_nodes()
        statuses = [node.subscribe(topic, newest_only=True) for topic in STATUS_TOPICS]
        ages: list[float] = []
        deadline = time.monotonic() + listen_s
        while time.monotonic() < deadline and len(ages) < 3 * len(statuses):
            for subscription in statuses:
                item = subscription.recv(timeout=0.05)
                if item is not None:
                    ages.append(item.age_s)
        alive = sorted(watcher.alive)
    found = [passed("bus", f"{options.profile or 'local'} profile, {where}, robot {options.robot!r}; "
                           f"nodes: {', '.join(alive) or 'none yet'}")]
    if not ages:
        return found + [Finding("clock offset", Verdict.SKIP,
                                f"no driver status heard in {listen_s:g} s",
                                "start the drivers (`ease drive`) to measure the offset to their machine")]
    offset_ms = 1e3 * sorted(ages)[len(ages) // 2]  # the median: transit included, under 1 ms on a LAN
    detail = f"{offset_ms:+.1f} ms between the drivers' clock and this one (median of {len(ages)} statuses)"
    if abs(offset_ms) > CLOCK_WARN_MS:
        return found + [Finding("clock offset", Verdict.WARN, detail,
                                "synchronise the machines' clocks (chrony or systemd-timesyncd against one "
                                "NTP server); the agent's frame ages and latency figures assume one clock")]
    return found + [passed("clock offset", detail)]


def _fix_for(problem: str) -> str:
    if "no router answers" in problem:
        return "start the router on the robot (`ease router --config router.toml`), or fix [bus] router"
    if "certificate" in problem or "refused" in problem:
        return "make the certificates again with `ease certs` (docs/deployment.md, the refusal table)"
    return "check the [bus] table of the config (docs/deployment.md)"
