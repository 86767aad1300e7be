"""Why the focus PID loses the person: each lost session of the shipped `ease_focus_pid`, logged
frame by frame beside the twin's truth, and the loss put in one of a few classes.

A session is lost by AD-VAT's rule (the tracking reward at -1 for more than 20 frames: the
person far off the camera's axis or far away). What the agent did just before is what the
classes tell apart, read over the second before the person last left the view:

- `close`: the person came within `CLOSE_M` of the camera (they fill the image; the focus,
  the row's distance and the gate were made for a person standing off);
- `distractor`: the focus point (what the target filter was given) was on another person
  (`ON_PERSON_RAD` of their bearing) more often than on the target;
- `background`: the focus was on neither (a wall's edge, a band, the floor);
- `track_off`: the focus was on the target, but the Kalman track the steering follows was not
  (its gate refused the focus, or the track held an old place);
- `outran`: focus and track were both on the target, yet the person left the view (the
  steering too slow for them);
- `never`: the focus was on the target in under a tenth of the first 3 s (the track started
  on the background and never had the person).

The truth is read only to score and classify, after each frame's decision. Tuning seeds
1000-1009 by default (outside the headline table's 0-19).

    .venv/bin/python benchmarks/measure_loss_causes.py --scenarios city,office [--seeds 1000-1009]

Writes benchmarks/results/loss_causes.json (per session: AR, AL, the class and the figures it
was read from; per scenario: the counts).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
import torch
from common import finish
from measure_focus_measures import TUNING_SEEDS, shipped_model

from ease_agent.control.controller import EaseController
from ease_agent.control.steering import bearing_of
from ease_agent.evaluation.policies import focus_controller
from sim_twin.env import EaseTrackEnv
from sim_twin.task.tracking import LOST_REWARD, SESSION_STEPS

CLOSE_M = 1.0
#: The focus is on the target when its column lies within the target's image box widened by half
#: a cell of the 7 x 7 grid (the focus is a cell's point), and on another person when its bearing
#: is within ON_PERSON_RAD of theirs (a person's half-width at 2.5 m and half a cell).
HALF_CELL_PX = 16
ON_PERSON_RAD = math.radians(12.0)
FRAME_HZ = 30


def frames_of_session(scenario: str, seed: int) -> list[dict[str, Any]]:
    """One 60-s session, the shipped default, each frame's focus beside the truth."""
    torch.set_num_threads(1)
    controller = EaseController(shipped_model(), focus_controller())
    env = EaseTrackEnv(scenario, max_steps=SESSION_STEPS)
    try:
        frame, info = env.reset(seed=seed)
        controller.reset()
        log: list[dict[str, Any]] = []
        while True:
            decision = controller.decide(frame, bumper=bool(info.get("bumper")))
            track = controller.target
            assert env.world is not None and track is not None
            others = [env.world.bearing_from_camera(p.x, p.y)[0] for p in env.world.distractors]
            column = None if decision.focus is None else decision.focus[0]
            log.append({"distance": info["distance"], "in_view": info["in_view"], "box": info["box"],
                        "column": column, "focus": None if column is None else bearing_of(column, env.width),
                        "others": others, "track": track.point[0] if track.started else None,
                        "refused": track.rejected})
            frame, reward, terminated, truncated, info = env.step(decision.action)
            log[-1]["reward"] = reward
            if terminated or truncated:
                return log
    finally:
        env.close()


def on_target(frame: dict[str, Any], key: str = "column") -> bool:
    """Whether the frame's focus column (or with `key` "track", the track's) is on the target."""
    column, box = frame[key], frame["box"]
    return column is not None and box is not None and box[0] - HALF_CELL_PX <= column <= box[2] + HALF_CELL_PX


def on_other(frame: dict[str, Any]) -> bool:
    focus = frame["focus"]
    near = any(abs(focus - b) < ON_PERSON_RAD for b in frame["others"]) if focus is not None else False
    return near and not on_target(frame)


def classify(log: list[dict[str, Any]]) -> dict[str, Any]:
    """The session's score and, if lost, its class and the figures it rests on."""
    rewards = [f["reward"] for f in log]
    lost = sum(r <= LOST_REWARD for r in rewards[-21:]) == 21 and len(log) < SESSION_STEPS
    out: dict[str, Any] = {"AR": round(float(sum(rewards)), 1), "AL": len(log), "lost": lost}
    first = log[:3 * FRAME_HZ]
    out["on_target_first_3s"] = round(float(np.mean([on_target(f) for f in first])), 2)
    if not lost:
        return out
    # The last frame the person was in view, and the second before it.
    last_seen = max((k for k, f in enumerate(log) if f["in_view"]), default=0)
    window = log[max(0, last_seen - FRAME_HZ):last_seen + 1]
    targeted = float(np.mean([on_target(f) for f in window]))
    elsewhere = float(np.mean([on_other(f) for f in window]))
    nearest = min(f["distance"] for f in window)
    measured = float(np.mean([f["focus"] is not None for f in window]))
    tracked = float(np.mean([on_target(f, "track") for f in window]))
    refused = (window[-1]["refused"] - window[0]["refused"]) / max(1, len(window) - 1)
    if out["on_target_first_3s"] < 0.1 and last_seen < 5 * FRAME_HZ:
        cause = "never"
    elif nearest < CLOSE_M:
        cause = "close"
    elif elsewhere > targeted:
        cause = "distractor"
    elif targeted >= 0.5:
        # On the person, and the track with it (the person outran the steering) or not (the
        # track's gate refused the focus, or it held an old place).
        cause = "outran" if tracked >= 0.5 else "track_off"
    else:
        cause = "background"
    out.update({"cause": cause, "last_seen_s": round(last_seen / FRAME_HZ, 1), "nearest_m": round(nearest, 2),
                "on_target": round(targeted, 2), "on_other": round(elsewhere, 2),
                "measured": round(measured, 2), "track_on_target": round(tracked, 2),
                "refused": round(refused, 2)})
    return out


def session(scenario: str, seed: int) -> dict[str, Any]:
    return {"scenario": scenario, "seed": seed, **classify(frames_of_session(scenario, seed))}


def parse_seeds(text: str) -> list[int]:
    if "-" in text:
        first, last = (int(part) for part in text.split("-"))
        return list(range(first, last + 1))
    return [int(part) for part in text.split(",")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", default="city,office")
    parser.add_argument("--seeds", default=f"{TUNING_SEEDS[0]}-{TUNING_SEEDS[-1]}")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    scenarios, seeds = args.scenarios.split(","), parse_seeds(args.seeds)
    jobs = [(scenario, seed) for scenario in scenarios for seed in seeds]
    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        sessions = list(pool.map(session, *zip(*jobs, strict=True)))
    for s in sessions:
        print(s, flush=True)
    counts = {scenario: dict(Counter(s.get("cause", "kept") for s in sessions if s["scenario"] == scenario))
              for scenario in scenarios}
    print(counts)
    finish("loss_causes", {"seeds": seeds, "close_m": CLOSE_M, "half_cell_px": HALF_CELL_PX,
                           "on_person_deg": math.degrees(ON_PERSON_RAD),
                           "counts": counts, "sessions": sessions}, quick=False)


if __name__ == "__main__":
    main()
