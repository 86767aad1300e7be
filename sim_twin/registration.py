"""The twin's gymnasium environments by name (`EaseTrack-Room-v0`, `-City-`, `-Urban-`,
`-Office-`: one per registered scenario). Registering names imports nothing of the twin:
pybullet and the world load only when an environment is made."""

from __future__ import annotations

import gymnasium as gym

from sim_twin.scenarios import SCENARIOS  # data only: no pybullet


def register_environments() -> None:
    for scenario in SCENARIOS:
        env_id = f"EaseTrack-{scenario.capitalize()}-v0"
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="sim_twin.env:EaseTrackEnv", kwargs={"scenario": scenario},
                         max_episode_steps=None)
