"""Gymnasium environments for active tracking in the twin: `EaseTrack-Room-v0`, `-City-`,
`-Urban-`, `-Office-`.

Observation: the RGB camera image. Action: one of the seven motion primitives, held for one
camera frame (1/30 s). Reward: AD-VAT's tracking reward. An episode ends at 500 steps
(truncated) or when the reward has been at or below -0.99 for more than 20 steps in a row
(terminated: the target is lost). `info` carries the ground truth. Seeded and deterministic.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from firmware_bridge.bus.topics import FRAME_S
from sim_twin import scenarios
from sim_twin.task.primitives import PRIMITIVES, Primitive
from sim_twin.task.tracking import LOST_REWARD, LOST_STEPS, MAX_STEPS
from sim_twin.world import TwinWorld, WorldConfig


class EaseTrackEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, scenario: str | scenarios.Scenario = "room", width: int = 224, height: int = 224,
                 render_mode: str | None = "rgb_array", primitives: tuple[Primitive, ...] = PRIMITIVES,
                 max_steps: int = MAX_STEPS, observe: bool = True, depth: bool = False,
                 **world_options: Any) -> None:
        # The scenario's name (what traces and reports carry); a Scenario object (from a file)
        # goes to the world as it is.
        self.scenario_spec = scenario
        self.scenario = scenarios.resolve(scenario).name
        self.width, self.height = width, height
        self.primitives, self.max_steps = primitives, max_steps
        self.render_mode = render_mode
        self.world_options = world_options
        self.observation_space = gym.spaces.Box(0, 255, (height, width, 3), np.uint8)
        self.action_space = gym.spaces.Discrete(len(primitives))
        self.world: TwinWorld | None = None
        # observe=False: nothing is rendered and every observation is this black frame, for a
        # policy that acts on the truth alone (the physics and the truth are the same).
        self._blank = None if observe else np.zeros((height, width, 3), np.uint8)
        self._frame: np.ndarray | None = None
        # depth=True: each step's info carries the frame's depth ("depth", H x W metres along the
        # optical axis, the D435's aligned depth stream) from the same render.
        self.depth = depth and observe
        self._depth: np.ndarray | None = None
        self._steps = self._lost = 0

    def _info(self) -> dict[str, Any]:
        assert self.world is not None
        truth = self.world.truth()
        return {"time": truth.time, "robot": truth.robot, "target": truth.target,
                "distance": truth.distance, "bearing": truth.bearing, "in_view": truth.in_view,
                "box": truth.box, "action": truth.action.action.name, "action_index": truth.action.index,
                "action_start": truth.action.start, "tracking_reward": truth.tracking_reward,
                "bumper": self.world.bumper(), **({"depth": self._depth} if self.depth else {})}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):  # type: ignore[override]
        """A new episode. Its world's seed is drawn from `seed`, unless `options` names it
        ({"world_seed": S}: the world `ease twin --seed S` builds, to score a live session's
        own scene in lock-step)."""
        super().reset(seed=seed)
        if self.world is not None:
            self.world.close()
        chosen = (options or {}).get("world_seed")
        world_seed = int(chosen) if chosen is not None else int(self.np_random.integers(0, 2**31 - 1))
        self.world = TwinWorld(WorldConfig(scenario=self.scenario_spec, seed=world_seed, width=self.width,
                                           height=self.height, **self.world_options))
        self._steps = self._lost = 0
        self._frame = self._observe()
        return self._frame, self._info()

    def step(self, action: int):  # type: ignore[override]
        primitive = self.primitives[int(action)]
        return self.step_velocity(primitive.linear, primitive.angular)

    def step_velocity(self, linear: float, angular: float):  # type: ignore[no-untyped-def]
        """One frame with the base driven at (linear m/s, angular rad/s) instead of a primitive:
        for a harness that puts a command path (filter, latency, ramps) between the policy and
        the wheels. Returns what `step` does."""
        assert self.world is not None, "call reset() first"
        self.world.robot.drive(linear, angular)
        self.world.step(FRAME_S)
        self._frame = self._observe()
        info = self._info()
        reward = float(info["tracking_reward"])
        self._steps += 1
        self._lost = self._lost + 1 if reward <= LOST_REWARD else 0
        terminated = self._lost > LOST_STEPS
        truncated = self._steps >= self.max_steps
        return self._frame, reward, terminated, truncated, info

    def point_head(self, pan: float) -> None:
        """Turn the camera head to `pan` (rad, left positive; the tilt stays as it is) during the
        next step: the twin's pan servo, position-controlled at up to pi rad/s."""
        assert self.world is not None, "call reset() first"
        self.world.robot.set_joint_targets({"pan": float(pan)})

    def _observe(self) -> np.ndarray:
        assert self.world is not None
        if self._blank is not None:
            return self._blank
        if self.depth:
            frame, self._depth = self.world.render_with_depth()
            return frame
        return self.world.render()

    def render(self) -> np.ndarray | None:
        return self._frame

    def close(self) -> None:
        if self.world is not None:
            self.world.close()
            self.world = None
