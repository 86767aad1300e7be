"""A recorded session replayed into the agent gives the same event boundaries as the live run:
the agent is deterministic given the same frames. The twin runs slowly enough (4 fps) that the
live agent processes every frame, so live and replayed agents see the same stream."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from firmware_bridge.bus.topics import Topic, spec
from firmware_bridge.record.mcap_file import read_messages

# Learns, trains or compares learned behaviour: the suite runs it again under other CPU kernels.
pytestmark = pytest.mark.learning

FPS = 4


def messages(path: Path, topic: str) -> list:
    recorded = read_messages(path, [Topic(topic)])
    return [(log_ns, spec(topic).decode(payload)) for _, log_ns, payload in recorded]


def run_agent(spawn, checkpoint: Path, recording: Path, source) -> dict:  # type: ignore[no-untyped-def]
    """The agent and a recorder up first, then `source()` publishes the frames; returns the
    agent's final status."""
    agent = spawn("agent", "--checkpoint", str(checkpoint), "--stale-frame-s", "2", "--threads", "1",
                  "--json", ease=True)
    agent.wait_ready(120)
    recorder = spawn("record", "--out", str(recording), "--no-progress", ease=True)
    recorder.wait_ready(60)
    time.sleep(2.0)  # both subscriptions known on the bus before the first frame
    source()
    time.sleep(3.0)  # the last frames through the agent
    assert agent.terminate(30) == 0, agent.stderr_text()[-2000:]
    assert recorder.terminate(30) == 0
    return json.loads(agent.lines[-1])


@pytest.mark.timeout(420)
def test_a_replayed_session_gives_the_live_boundaries(spawn, small_checkpoint, tmp_path: Path) -> None:
    live = tmp_path / "live.mcap"

    def twin() -> None:
        twin = spawn("twin", "--scenario", "room", "--seed", "5", "--fps", str(FPS), "--duration", "40",
                     ease=True)
        assert twin.process.wait(150) == 0, twin.stderr_text()[-2000:]

    live_status = run_agent(spawn, small_checkpoint, live, twin)
    assert live_status["frames_skipped"] == 0, live_status  # the premise: every frame was processed
    live_events = [e for _, e in messages(live, "agent/events")]
    assert len(live_events) >= 2, "too few boundaries to compare"
    frames = messages(live, "camera/color")
    # The live agent's first frame opens its first segment; replay from that frame on.
    first = live_events[0].segment_start_seq
    start = next(i for i, (_, f) in enumerate(frames) if f.header.seq == first)
    offset_s = ((frames[start - 1][0] + frames[start][0]) / 2 - frames[0][0]) / 1e9 if start else 0.0

    replayed = tmp_path / "replayed.mcap"

    def replay() -> None:
        player = spawn("replay", str(live), "--topics", "camera/color", "--start", f"{offset_s:.3f}",
                       ease=True)
        assert player.process.wait(150) == 0, player.stderr_text()

    replay_status = run_agent(spawn, small_checkpoint, replayed, replay)
    assert replay_status["frames_skipped"] == 0, replay_status
    replay_events = [e for _, e in messages(replayed, "agent/events")]
    assert [e.frame_seq for e in replay_events] == [e.frame_seq for e in live_events]
    assert [round(e.score, 4) for e in replay_events] == [round(e.score, 4) for e in live_events]
