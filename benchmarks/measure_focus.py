"""Where perception's focus point u_t falls while the robot drives: on the person or not, for the
seeded random encoder (batch norm recalibrated in the twin) and for a twin-pretrained one
(`ease pretrain`). Three room episodes, the person starting within +-34 degrees, the robot
driving random primitives (each held 5 to 30 frames), frames after the first 40 with the person
in view: the distance from u_t to the centre of the person's box (share of the image width) and,
with the person more than 20 px off centre, how often u_t is on the person's side.

    .venv/bin/python benchmarks/measure_focus.py --weights runs/person_encoder.pt

Writes benchmarks/results/focus.json.
"""

from __future__ import annotations

import argparse
import random

import numpy as np
import torch
from common import finish, twin_frames

from ease_agent.control.primitives import PRIMITIVES
from ease_agent.perception.encoder import EncoderConfig
from ease_agent.perception.pipeline import Perception, PerceptionConfig
from firmware_bridge.protocols.kobuki.kinematics import velocity_to_wheels
from sim_twin.world import TwinWorld, WorldConfig

SIZE = 224


def focus_on_person(weights: str, episodes: int, steps: int) -> dict[str, float]:
    perception = Perception(PerceptionConfig(encoder=EncoderConfig(weights=weights)))
    if weights == "random":
        perception.calibrate(twin_frames(64, seed=77))
    rng = random.Random(5)
    distances, same_side = [], []
    for episode in range(episodes):
        world = TwinWorld(WorldConfig(scenario="room", seed=500 + episode, target_bearing=(-0.6, 0.6)))
        perception.reset()
        held = 0
        for step in range(steps):
            if held == 0:
                primitive, held = rng.choice(PRIMITIVES), rng.randint(5, 30)
                world.robot.set_wheel_speeds(*velocity_to_wheels(primitive.linear, primitive.angular))
            held -= 1
            world.step(1 / 30)
            result = perception.step(world.render())
            truth = world.truth()
            if step < 40 or result.attention is None or truth.box is None or not truth.in_view:
                continue
            centre = (truth.box[0] + truth.box[2]) / 2
            focus = result.attention.point[0]
            distances.append(abs(focus - centre) / SIZE)
            if abs(centre - SIZE / 2) > 20:
                same_side.append((focus - SIZE / 2) * (centre - SIZE / 2) > 0)
        world.close()
    return {"focus_to_person_width_share": float(np.mean(distances)),
            "focus_on_person_side": float(np.mean(same_side)),
            "frames": len(distances), "frames_off_centre": len(same_side)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--weights", required=True, help="a twin-pretrained encoder (ease pretrain)")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    torch.set_num_threads(2)
    record = {name: focus_on_person(weights, args.episodes, args.steps)
              for name, weights in (("random", "random"), ("pretrained", args.weights))}
    finish("focus", record, quick=False)


if __name__ == "__main__":
    main()
