"""Scoring a live session from the bus: the twin's ground truth per camera frame against the
agent's events, keyframes and final status (what `ease sim` prints)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ease_agent import COMMAND_SOURCE
from ease_agent.evaluation.boundary_scores import RELAXED, mean_over
from firmware_bridge.bus.messages import AgentStatus, EventBoundary, GroundTruth, VelocityCommand
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic
from sim_twin.task.tracking import in_view_share, split_episodes, summarise, tracking_reward


def true_boundaries(truths: list[GroundTruth]) -> list[int]:
    """Camera frames at which the target's action changes."""
    ordered = sorted(truths, key=lambda t: t.frame_seq)
    pairs = zip(ordered, ordered[1:], strict=False)
    return [b.frame_seq for a, b in pairs if b.action_index != a.action_index]


def agent_stamps(commands: list[VelocityCommand]) -> list[int]:
    """The header stamps of the agent's own velocity commands among `commands` (a teleop or
    another commander on the same topic does not count)."""
    return [c.header.stamp_ns for c in commands if c.source == COMMAND_SOURCE]


def while_the_agent_commanded(truths: list[GroundTruth], command_stamps: list[int]) -> list[GroundTruth]:
    """The truths of the frames the agent was running for: stamped from its first velocity
    command to its last (`agent_stamps`; it commands every frame, and a last stop as it closes).
    A session's twin starts before the agent and may publish on while it shuts down (a Rerun
    file closing took seconds under load); the live observer and a recording are both cut this
    way, by the publishers' stamps, so they score the same frames. No agent command: none (it
    never drove)."""
    if not command_stamps:
        return []
    begin, end = min(command_stamps), max(command_stamps)
    return [t for t in truths if begin <= t.header.stamp_ns <= end]


class SessionObserver:
    """Collects a live session from the bus while it runs; `summary` scores the frames from the
    agent's first command to its last, as `recording_summary` scores a recording of it."""

    def __init__(self, node: Node) -> None:
        self._truth = node.subscribe(Topic.SIM_GROUND_TRUTH, capacity=100_000)
        self._events = node.subscribe(Topic.AGENT_EVENTS, capacity=10_000)
        self._keyframes = node.subscribe(Topic.AGENT_KEYFRAMES, capacity=10_000)
        self._status = node.subscribe(Topic.AGENT_STATUS, newest_only=True)
        self._commands = node.subscribe(Topic.BASE_CMD_VEL, capacity=100_000)
        #: The stamps of the agent's velocity commands: they bound the frames scored.
        self.command_stamps: list[int] = []
        #: The agent's newest status on the bus (once a second): the summary's source when the
        #: agent dies without printing its final one.
        self.last_status: AgentStatus | None = None
        self.truths: list[GroundTruth] = []
        self.events: list[EventBoundary] = []
        self.keyframes = 0

    def pump(self, timeout: float) -> None:
        first = self._truth.recv(timeout)
        for item in [first, *iter(lambda: self._truth.recv(0), None)]:
            if item is not None:
                self.truths.append(item.message)
        self.events += [i.message for i in iter(lambda: self._events.recv(0), None)]
        self.keyframes += sum(1 for _ in iter(lambda: self._keyframes.recv(0), None))
        self.command_stamps += agent_stamps([i.message for i in iter(lambda: self._commands.recv(0), None)])
        if (status := self._status.recv(0)) is not None:
            self.last_status = status.message

    def summary(self, status: AgentStatus, rrd: Path | None, mcap: Path | None = None) -> dict[str, Any]:
        truths = while_the_agent_commanded(self.truths, self.command_stamps)
        files = {"rrd": str(rrd) if rrd else None, "mcap": str(mcap) if mcap else None}
        return session_summary(truths, self.events, self.keyframes, status, files)


def session_summary(truths: list[GroundTruth], events: list[EventBoundary], keyframes: int,
                    status: AgentStatus, files: dict[str, str | None]) -> dict[str, Any]:
    """What `ease sim` prints: the agent's final status, its events against the true action
    changes, and tracking by AD-VAT's rule applied to the ground truth of every camera frame."""
    truths = sorted(truths, key=lambda t: t.frame_seq)
    truth_boundaries = true_boundaries(truths)
    first = truths[0].frame_seq if truths else 0
    predicted = [e.frame_seq for e in events if e.frame_seq >= first]
    episodes = split_episodes(tracking_reward(t.target_distance, t.target_bearing) for t in truths)
    tracking = summarise(episodes) if episodes else None
    return {
        "frames": status.frames_processed,
        "fps": round(status.rate_hz, 2),
        "skipped_frames": status.frames_skipped,
        "latency_ms": {"p50": round(status.latency_p50_ms, 1), "p99": round(status.latency_p99_ms, 1)},
        "events": {"predicted": len(predicted), "ground_truth": len(truth_boundaries),
                   "f1_relaxed": round(mean_over(predicted, truth_boundaries, RELAXED).f1, 3)},
        "keyframes": keyframes,
        "tracking": {"AR": round(tracking.ar_mean, 1) if tracking else 0.0,
                     "AL": round(tracking.al_mean, 1) if tracking else 0.0,
                     "episodes": tracking.episodes if tracking else 0,
                     "in_view": round(in_view_share([t.target_in_view for t in truths]), 3)},
        "camera_frames": len(truths),
        "interventions": status.interventions or {},
        "files": files,
    }


def recording_summary(path: Path) -> dict[str, Any]:
    """The same summary from a recording of a twin session (`ease record`, or `ease sim`'s own),
    which holds the twin's ground truth, the agent's events and keyframes and its status."""
    from firmware_bridge.bus.topics import spec
    from firmware_bridge.record.mcap_file import read_messages

    wanted = (Topic.SIM_GROUND_TRUTH, Topic.AGENT_EVENTS, Topic.AGENT_KEYFRAMES, Topic.AGENT_STATUS,
              Topic.BASE_CMD_VEL)
    found: dict[str, list[tuple[int, Any]]] = {topic.value: [] for topic in wanted}
    for topic, log_ns, payload in read_messages(path, wanted):
        found[topic.value].append((log_ns, spec(topic).decode(payload)))
    statuses = found[Topic.AGENT_STATUS.value]
    if not statuses:
        raise ValueError(f"{path} holds no {Topic.AGENT_STATUS.value}: the agent was not running")
    # Score the frames the agent was running for, as the live observer does (the recording
    # usually starts earlier, with the twin, and may go on after the agent stopped). Without
    # its commands (a recording of other topics), from its first status to its last: they come
    # once a second, so up to a second goes off each end.
    stamps = agent_stamps([m for _, m in found[Topic.BASE_CMD_VEL.value]])
    if stamps:
        truths = while_the_agent_commanded([m for _, m in found[Topic.SIM_GROUND_TRUTH.value]], stamps)
    else:
        begin, end = statuses[0][0], statuses[-1][0]
        truths = [m for t, m in found[Topic.SIM_GROUND_TRUTH.value] if begin <= t <= end]
    if not truths:
        raise ValueError(f"{path} holds no {Topic.SIM_GROUND_TRUTH.value} while the agent ran: it was not "
                         "recorded from the twin, so there is no ground truth to score against")
    return session_summary(truths, [m for _, m in found[Topic.AGENT_EVENTS.value]],
                           len(found[Topic.AGENT_KEYFRAMES.value]), statuses[-1][1],
                           {"rrd": None, "mcap": str(path)})
