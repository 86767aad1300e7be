"""The live command path in a lock-step episode (`evaluation/command_path.py`): a decision reaches
the twin's wheels late and ramped, as it does through `ease agent`, and at once without it."""

from __future__ import annotations

import math

import pytest

from ease_agent.evaluation.command_path import CommandPathConfig, LiveCommandPath
from sim_twin.env import EaseTrackEnv
from sim_twin.task.primitives import INDEX


def heading_after(env: EaseTrackEnv | LiveCommandPath, frames: int, action: str = "turn_left") -> list[float]:
    """The robot's heading change after each of `frames` frames of one primitive."""
    _, info = env.reset(seed=3)
    start, turned = info["robot"][2], []
    for _ in range(frames):
        _, _, _, _, info = env.step(INDEX[action])
        turned.append(math.remainder(info["robot"][2] - start, math.tau))
    return turned


@pytest.fixture
def twin() -> EaseTrackEnv:
    env = EaseTrackEnv("room", observe=False)  # the physics only: nothing here looks
    yield env
    env.close()


def test_a_decision_arrives_late_and_ramped_through_the_live_path(twin: EaseTrackEnv) -> None:
    direct = heading_after(twin, 30)
    delayed = heading_after(LiveCommandPath(twin, CommandPathConfig(command_filter=False, delay_frames=2,
                                                                    base_ramp=False)), 30)
    live = heading_after(LiveCommandPath(twin, CommandPathConfig(delay_frames=1)), 30)
    turn = math.radians(30)  # turn_left's rate
    assert direct[0] > 0.5 * turn / 30  # the first frame already turns
    assert abs(delayed[1]) < 0.1 * turn / 30 < delayed[2]  # nothing for two frames, then the turn
    assert delayed[-1] == pytest.approx(direct[-3], rel=0.15)
    # Filtered and ramped: slower at first, the same rate once it has arrived.
    assert 0 < live[5] < 0.7 * direct[5]
    assert live[-1] - live[-6] == pytest.approx(direct[-1] - direct[-6], rel=0.2)


def test_the_path_starts_afresh_with_each_episode(twin: EaseTrackEnv) -> None:
    path = LiveCommandPath(twin, CommandPathConfig(delay_frames=3))
    first = heading_after(path, 10)
    again = heading_after(path, 10)  # no command left in flight, the ramp back at rest
    assert again == pytest.approx(first, abs=1e-9)
    assert path.scenario == "room"  # the environment's own attributes pass through


def test_a_negative_delay_is_refused() -> None:
    with pytest.raises(ValueError, match="delay_frames"):
        CommandPathConfig(delay_frames=-1)
