"""Frames from the twin, shared by the perception tests (rendered once per session), and a small
agent checkpoint for the tests that run the agent as a process."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from ease_agent import checkpoint
from ease_agent.control.q_network import LstmQNetwork
from ease_agent.perception.pipeline import Perception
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


@pytest.fixture(scope="session")
def small_checkpoint(tmp_path_factory: pytest.TempPathFactory, twin_frames) -> Path:  # type: ignore[no-untyped-def]
    perception = Perception()
    perception.calibrate(twin_frames)
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("agent") / "agent.pt"
    model = checkpoint.AgentModel(perception, LstmQNetwork(hidden=64), info={"variant": "ease"})
    checkpoint.save(path, model, compact=True)
    return path
