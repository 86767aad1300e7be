"""Where perception's focus point u_t falls while the robot drives: on the person or not, for the
seeded random encoder (batch norm recalibrated in the twin), for EfficientNet-Lite0's ImageNet
weights (no label of the twin) and for the twin-pretrained B0 (`ease pretrain`, supervised by
the twin's person masks; by default the one the shipped checkpoint carries). Three room episodes,
the person starting within +-34 degrees, the robot
driving random primitives (each held 5 to 30 frames), frames after the first 40 with the person
in view: the distance from u_t to the centre of the person's box (share of the image width) and,
with the person more than 20 px off centre, how often u_t is on the person's side.

    .venv/bin/python benchmarks/measure_focus.py [--weights runs/person_encoder.pt]

Writes benchmarks/results/focus.json.
"""

from __future__ import annotations

import argparse
import random
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch
from common import finish, twin_frames

from ease_agent.perception.encoder import LITE0, EncoderConfig
from ease_agent.perception.pipeline import Perception, PerceptionConfig
from sim_twin.task.primitives import PRIMITIVES
from sim_twin.world import TwinWorld, WorldConfig

SIZE = 224


def drive_at_random(world: TwinWorld, rng: random.Random, steps: int) -> Iterator[int]:
    """Drive `world`'s robot on random primitives, each held 5 to 30 frames, one camera frame of
    simulated time per step; yields each step's index after the world has advanced."""
    held = 0
    for step in range(steps):
        if held == 0:
            primitive, held = rng.choice(PRIMITIVES), rng.randint(5, 30)
            world.robot.drive(primitive.linear, primitive.angular)
        held -= 1
        world.step(1 / 30)
        yield step


def focus_on_person(encoder: EncoderConfig, episodes: int, steps: int) -> dict[str, float]:
    perception = Perception(PerceptionConfig(encoder=encoder))
    if encoder.weights == "random":
        perception.calibrate(twin_frames(64, seed=77))
    rng = random.Random(5)
    distances, same_side = [], []
    for episode in range(episodes):
        world = TwinWorld(WorldConfig(scenario="room", seed=500 + episode, target_bearing=(-0.6, 0.6)))
        perception.reset()
        for step in drive_at_random(world, rng, steps):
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


#: Where `ease pretrain --out runs/person_encoder.pt` (docs/control.md) leaves the twin-pretrained B0.
TWIN_PRETRAINED = Path("runs/person_encoder.pt")


def twin_pretrained_encoder(weights: str | None) -> str:
    """The twin-pretrained B0's state-dict file (supervised by the twin's person masks). The
    shipped checkpoints carried it until they were retrained on the label-free Lite0; now it is
    `ease pretrain`'s file, which this refuses to guess at."""
    path = Path(weights) if weights else TWIN_PRETRAINED
    if not path.is_file():
        raise SystemExit(f"no twin-pretrained encoder at {path}: make one with `ease pretrain --out "
                         f"{TWIN_PRETRAINED}` (16 min) or give its file")
    return str(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--weights",
                        help=f"the twin-pretrained encoder (ease pretrain; default {TWIN_PRETRAINED})")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    torch.set_num_threads(2)
    encoders = {"random": EncoderConfig(weights="random"),
                "lite0_imagenet": EncoderConfig(weights="imagenet", architecture=LITE0),
                "pretrained": EncoderConfig(weights=twin_pretrained_encoder(args.weights))}
    record = {name: focus_on_person(encoder, args.episodes, args.steps) for name, encoder in encoders.items()}
    finish("focus", record, quick=False)


if __name__ == "__main__":
    main()
