"""Frames from the twin, shared by the perception tests (rendered once per session)."""

from __future__ import annotations

import numpy as np
import pytest

from sim_twin.world import TwinWorld, WorldConfig


@pytest.fixture(scope="session")
def twin_frames() -> list[np.ndarray]:
    world = TwinWorld(WorldConfig(scenario="city", seed=1))
    frames = []
    for _ in range(48):
        world.step(1 / 30)
        frames.append(world.render())
    world.close()
    return frames
