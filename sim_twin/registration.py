"""The twin's gymnasium environments by name (`EaseTrack-Room-v0`, `-City-`, `-Urban-`,
`-Office-`, `-Hard-`: one per registered scenario). Registering names imports nothing of the
twin: pybullet and the world load only when an environment is made.

Two ways in, neither a side effect of `import sim_twin`:
- `gymnasium.make("sim_twin.registration:EaseTrack-Room-v0")`: gymnasium imports the module
  named before the colon, and this module registers the names when imported (gymnasium 1.x's way:
  it dropped the plugin entry points that 0.x read);
- the `gymnasium.envs` entry point of this package (`register_environments`), for tools that
  still discover environments through it.
"""

from __future__ import annotations

import gymnasium as gym

from sim_twin.scenarios import SCENARIOS  # data only: no pybullet

ENTRY_POINT_GROUP = "gymnasium.envs"


def environment_ids() -> tuple[str, ...]:
    return tuple(f"EaseTrack-{scenario.capitalize()}-v0" for scenario in SCENARIOS)


def register_environments() -> None:
    for env_id, scenario in zip(environment_ids(), SCENARIOS, strict=True):
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="sim_twin.env:EaseTrackEnv", kwargs={"scenario": scenario},
                         max_episode_steps=None)


register_environments()
