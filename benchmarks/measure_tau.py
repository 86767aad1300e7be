"""How the attention temperature tau spreads alpha in the twin: for each tau, the share of the
attention that falls on the person (their image box plus half a cell) while they move, and the
entropy of alpha (log 49 = 3.89 is uniform). Three scripted sequences (wave, walk, crouch after a
still start), the camera still, random encoder weights recalibrated on the sequence.

    .venv/bin/python benchmarks/measure_tau.py

Writes benchmarks/results/tau.json. The default tau (error_map.DEFAULT_TAU) is chosen from it.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from common import finish

from ease_agent.perception.error_map import attention
from ease_agent.perception.pipeline import Perception
from sim_twin.people import Action, Script
from sim_twin.world import TwinWorld, WorldConfig

TAUS = (0.1, 0.25, 0.5, 1.0, 2.0, 4.0)
CELL = 224 / 7


def person_cells(box: tuple[float, float, float, float]) -> np.ndarray:
    centres = (np.arange(7) + 0.5) * CELL
    in_x = (centres >= box[0] - CELL / 2) & (centres <= box[2] + CELL / 2)
    in_y = (centres >= box[1] - CELL / 2) & (centres <= box[3] + CELL / 2)
    return in_y[:, None] & in_x[None, :]


def main() -> None:
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()
    torch.set_num_threads(2)
    samples: dict[float, list[tuple[float, float, float]]] = {tau: [] for tau in TAUS}
    for seed, action in ((2, "wave"), (5, "walk"), (8, "crouch")):
        world = TwinWorld(WorldConfig(scenario="room", seed=seed))
        world.target.script = Script([Action("stop", 3), Action(action, 3, 0.4)])
        frames, truths = [], []
        for _ in range(180):
            world.step(1 / 30)
            frames.append(world.render())
            truths.append(world.truth())
        world.close()
        perception = Perception()
        perception.calibrate(frames[::5][:36])
        for index, frame in enumerate(frames):
            result = perception.step(frame)
            box = truths[index].box
            if index < 100 or result.cell_error is None or box is None:
                continue  # while the person moves, after the predictor has settled
            mask = person_cells(box)
            for tau in TAUS:
                alpha = attention(result.cell_error, 224, 224, tau).alpha.numpy()
                samples[tau].append((float(alpha[mask].sum()), float(-(alpha * np.log(alpha + 1e-12)).sum()),
                                     float(mask.mean())))
    record = {}
    for tau, values in samples.items():
        array = np.array(values)
        record[f"tau_{tau:g}"] = {"attention_on_person": float(array[:, 0].mean()),
                                  "alpha_entropy": float(array[:, 1].mean()),
                                  "person_area_share": float(array[:, 2].mean()), "frames": len(values)}
    finish("tau", record, quick=False)


if __name__ == "__main__":
    main()
