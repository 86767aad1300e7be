"""What the focus steering measures u_t from, closed loop: the shipped `ease_focus_pid` (the
shipped checkpoint through ONNX Runtime, not learning at test time) with its focus measured on
the error map as perception gives it (`raw`, the default), with whole-row changes taken out
(`bands`: `ControllerConfig.focus_measure`), averaged over frames (`smooth`:
`focus_smoothing` 0.7), and both. When the base starts or stops it pitches, and every
horizontal edge of a wall or a desk moves a row across the image's whole width; in the twin's
office the raw peak left the person for such bands in the first second (docs/control.md, "The
focus measurement").

60-s sessions on tuning seeds 1000-1009 (outside the headline table's 0-19); the twin's truth
scores, nothing reads it while the sessions run.

    .venv/bin/python benchmarks/measure_focus_measures.py --scenario office [--quick]

Writes benchmarks/results/focus_measures-SCENARIO.json.
"""

from __future__ import annotations

import argparse
import time

import torch
from common import finish
from measure_lite0_focus_steering import summary

from ease_agent import checkpoint
from ease_agent.control.controller import ControllerConfig, EaseController
from ease_agent.evaluation.episodes import ControllerPolicy, run_episodes
from ease_agent.evaluation.policies import checkpoint_of
from ease_agent.evaluation.tracking import SESSION_STEPS

TUNING_SEEDS = tuple(range(1000, 1010))

VARIANTS: dict[str, dict[str, object]] = {
    "raw": {}, "bands": {"focus_measure": "bands"}, "smooth": {"focus_smoothing": 0.7},
    "bands_smooth": {"focus_measure": "bands", "focus_smoothing": 0.7}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="office")
    parser.add_argument("--variants", default=",".join(VARIANTS), help=f"from {', '.join(VARIANTS)}")
    parser.add_argument("--quick", action="store_true", help="one short session, nothing written")
    args = parser.parse_args()
    torch.set_num_threads(1)
    frames, seeds = (300, TUNING_SEEDS[:1]) if args.quick else (SESSION_STEPS, TUNING_SEEDS)
    model = checkpoint.load(checkpoint_of("ease_focus_pid"), threads=1, backend="onnxruntime")
    record: dict[str, object] = {"scenario": args.scenario, "seeds": list(seeds), "frames": frames}
    for name in args.variants.split(","):
        started = time.monotonic()
        config = ControllerConfig(steer="focus", **VARIANTS[name])  # type: ignore[arg-type]
        policy = ControllerPolicy(f"ease_focus_pid ({name})", EaseController(model, config))
        traces = run_episodes(policy, args.scenario, seeds, max_steps=frames)
        record[name] = {**summary(traces), "seconds": round(time.monotonic() - started)}
        print(name, record[name], flush=True)
    finish(f"focus_measures-{args.scenario}", record, quick=args.quick)


if __name__ == "__main__":
    main()
