"""End to end over real Zenoh: the shipped agent, as a process, against the twin, as a process,
turns after a person who walks across its view, whichever way the person goes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from waiting import collect, wait_for

from firmware_bridge.bus.messages import GroundTruth
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

# Learns, trains or compares learned behaviour: the suite runs it again under other CPU kernels.
pytestmark = pytest.mark.learning

WATCH_S = 8.0


def static_bearing(truth: GroundTruth, start: GroundTruth) -> float:
    """The person's bearing from where the robot started, had it not moved (rad, left positive)."""
    dx, dy = truth.target.x - start.robot.x, truth.target.y - start.robot.y
    angle = math.atan2(dy, dx) - start.robot.theta
    return math.atan2(math.sin(angle), math.cos(angle))


@pytest.mark.timeout(300)
@pytest.mark.parametrize("heading", [90, -90], ids=["walks-left", "walks-right"])
def test_the_agent_turns_after_a_person_walking_across_the_view(spawn, profile, heading: int) -> None:
    with Node("test_watcher", profile=profile, announce=False) as node:
        truths = node.subscribe(Topic.SIM_GROUND_TRUTH, capacity=2000)
        status = node.subscribe(Topic.AGENT_STATUS, capacity=100)
        # The agent first (it loads and warms up), then the world starts: the person walks from
        # straight ahead across the view from the first frame.
        agent = spawn("agent", "--threads", "1", ease=True)
        agent.wait_ready(120)
        spawn("twin", "--scenario", "room", "--seed", "11", "--target-bearing", "0", "--target-heading",
              str(heading), "--target-actions", "walk", ease=True)
        assert wait_for(lambda: any(m.frames_processed >= 5 for m in collect(status, 0.5)), timeout=120), \
            agent.stderr_text()[-2000:]
        seen = collect(truths, WATCH_S)
    assert len(seen) > 60
    start = seen[0]
    yaw = math.atan2(math.sin(seen[-1].robot.theta - start.robot.theta),
                     math.cos(seen[-1].robot.theta - start.robot.theta))
    side = 1 if heading > 0 else -1
    away = np.array([abs(static_bearing(t, start)) for t in seen])
    kept = np.array([abs(t.target_bearing) for t in seen])
    in_view = sum(t.target_in_view for t in seen) / len(seen)
    # The robot turned the way the person went, kept the person in view, and nearer the middle
    # of its view than standing still would have. (Measured with the shipped label-free agent:
    # a mean bearing of 15 degrees against 30 standing still, under every CPU kernel; the
    # twin-pretrained encoder's agent held 5-6 against 37. Its focus follows the person's
    # motion, so it trails them; standing still or turning the wrong way gives 1 or more.)
    assert side * yaw > math.radians(15), f"turned {math.degrees(yaw):.0f} deg"
    assert in_view >= 0.8, in_view
    assert kept.mean() < 0.7 * away.mean(), (math.degrees(kept.mean()), math.degrees(away.mean()))
