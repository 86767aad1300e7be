"""The frames a session is scored on: from the agent's first velocity command to its last, by
the publishers' stamps, so that `ease sim`'s live summary and `ease eval --recording` of the same
session count the same frames (the twin runs before the agent starts and after it stops)."""

from __future__ import annotations

import dataclasses

from ease_agent import COMMAND_SOURCE
from ease_agent.evaluation.session import agent_stamps, while_the_agent_commanded
from firmware_bridge.bus.messages import GroundTruth, Header, VelocityCommand
from firmware_bridge.bus.topics import Topic
from tests.support.samples import sample_messages


def _truths(stamps: range) -> list[GroundTruth]:
    truth = sample_messages()[Topic.SIM_GROUND_TRUTH]
    return [dataclasses.replace(truth, header=Header(stamp_ns=s, seq=s), frame_seq=s) for s in stamps]


def _command(stamp: int, source: str) -> VelocityCommand:
    return VelocityCommand(header=Header(stamp_ns=stamp), linear_x=0.0, angular_z=0.0, source=source)


def test_only_the_frames_between_the_agents_first_and_last_command_count() -> None:
    truths = _truths(range(0, 100))
    # Another commander (a teleop, the twin's own stop) before and after the agent does not widen it.
    commands = [_command(2, "teleop"), *(_command(s, COMMAND_SOURCE) for s in (40, 10, 25, 90)),
                _command(97, "teleop")]
    kept = while_the_agent_commanded(truths, agent_stamps(commands))
    assert [t.frame_seq for t in kept] == list(range(10, 91))


def test_no_agent_command_scores_no_frame() -> None:
    assert while_the_agent_commanded(_truths(range(0, 10)), agent_stamps([_command(5, "teleop")])) == []
