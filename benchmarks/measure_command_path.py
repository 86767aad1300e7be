"""Does the live command path cost the focus steering its person? `ease eval`'s lock-step episodes
set the wheels from the decided primitive at once; `ease sim` and the robot send it through the
agent's command filter, a frame or so of latency and the base's safety ramp
(`evaluation/command_path.py`). The shipped `ease_focus_pid` in the same 60-s sessions both ways:
directly (`direct`, what the headline table measures), the filter alone (`filter`), and the whole
path with one or two frames of delay (`live`, `live_delay2`).

Seeds: the headline table's room seeds named with `--seeds` (default 0, 1, 2, 5, 7, 8), and the
world `ease sim --seed S` itself runs (`--twin-seeds`: `WorldConfig(seed=S)`, not an episode
seed's drawn world), so the live session's own scene is scored in lock-step too.

    .venv/bin/python benchmarks/measure_command_path.py [--quick] [--paths direct,live]

Writes benchmarks/results/command_path.json (not with --quick).
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import torch
from common import finish
from measure_focus_measures import default_variant, focus_policy

from ease_agent.evaluation.command_path import CommandPathConfig, LiveCommandPath
from ease_agent.evaluation.episodes import run_episode
from sim_twin.env import EaseTrackEnv
from sim_twin.task.tracking import SESSION_STEPS

PATHS: dict[str, CommandPathConfig | None] = {
    "direct": None,
    "filter": CommandPathConfig(delay_frames=0, base_ramp=False),
    "live": CommandPathConfig(delay_frames=1),
    "live_delay2": CommandPathConfig(delay_frames=2)}


class TwinSeedEnv(EaseTrackEnv):
    """The world `ease twin --seed S` builds: the seed is the world's own, not drawn from it."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):  # type: ignore[override]
        return super().reset(seed=seed, options={**(options or {}), "world_seed": seed or 0})


def sessions(path: str, seeds: list[int], twin_seeds: bool, frames: int) -> list[dict[str, object]]:
    env: Any = (TwinSeedEnv if twin_seeds else EaseTrackEnv)("room", max_steps=frames)
    config = PATHS[path]
    if config is not None:
        env = LiveCommandPath(env, config)
    policy, out = focus_policy(default_variant()), []
    try:
        for seed in seeds:
            trace = run_episode(policy, env, seed)
            out.append({"seed": seed, "AR": round(trace.score.reward, 1), "AL": trace.score.length,
                        "kept": not trace.score.lost, "in_view": round(trace.in_view_share, 3)})
    finally:
        env.close()
    return out


def cell(done: list[dict[str, object]]) -> dict[str, object]:
    return {"AR": round(statistics.mean(float(d["AR"]) for d in done), 1),  # type: ignore[arg-type]
            "kept": f"{sum(bool(d['kept']) for d in done)}/{len(done)}", "sessions": done}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--paths", default=",".join(PATHS), help=f"from {', '.join(PATHS)}")
    parser.add_argument("--seeds", default="0,1,2,5,7,8", help="headline room seeds")
    parser.add_argument("--twin-seeds", default="0", help="worlds as `ease sim --seed S` builds them")
    parser.add_argument("--quick", action="store_true", help="one short session each, nothing written")
    args = parser.parse_args()
    torch.set_num_threads(1)
    seeds = [int(s) for s in args.seeds.split(",") if s]
    twin = [int(s) for s in args.twin_seeds.split(",") if s]
    frames = 150 if args.quick else SESSION_STEPS
    if args.quick:
        seeds, twin = seeds[:1], twin[:1]
    record: dict[str, object] = {"scenario": "room", "frames": frames, "seeds": seeds, "twin_seeds": twin}
    for path in args.paths.split(","):
        started = time.monotonic()
        record[path] = {"episode_seeds": cell(sessions(path, seeds, False, frames)),
                        "twin_seeds": cell(sessions(path, twin, True, frames)) if twin else None,
                        "seconds": round(time.monotonic() - started)}
        print(path, record[path], flush=True)
    finish("command_path", record, quick=args.quick)


if __name__ == "__main__":
    main()
