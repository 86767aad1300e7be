"""What the focus steering measures u_t from, closed loop: the shipped `ease_focus_pid` (the
shipped checkpoint through ONNX Runtime, not learning at test time) with its focus measured on
the error map as perception gives it (`raw`, the default before this measurement), with
whole-row changes taken out (`bands`: `ControllerConfig.focus_measure`), averaged over frames
(`smooth`: `focus_smoothing` 0.7), and both (`bands_smooth`, the default since). When the base
starts or stops it pitches, and every horizontal edge of a wall or a desk moves a row across the
image's whole width; in the twin's office the raw peak left the person for such bands in the
first second (docs/control.md, "The focus measurement"). These and the `TRACKS` variants keep a
lost track as it was when they were measured (not restarted). The `TRACKS` variants keep the
default measurement and change how the Kalman track on the focus starts (only on a focus that
persists, `confirm`) and whether a focus its gate keeps refusing takes it over (`takeover`);
the `RESTARTS` variants restart a lost track on the next focus (`restart`). The
`HEADS` variants move the camera head (`ControllerConfig.head`, docs/control.md "The camera head");
the `APPEARANCES` variants weigh the error map's cells by the track's colours before the focus is
taken (`ControllerConfig.appearance`), the `FLOORS` ones refuse a focus on a cell of less than the
view's colours as a measurement (`AppearanceConfig.measurement_floor`); the `GATES` variants take
the focus among the cells within the kept track's gate (`ControllerConfig.focus_in_gate`); the
`TURNS` variants move the track by the base's own turn (`ControllerConfig.turn_compensation`);
the `ROWS` one gives the track's row a slower motion than its column
(`TargetFilterConfig.row_acceleration_std_px`); the `WIDTHS` one narrows the track's measurement
noise (`TargetFilterConfig.measurement_std_px`, so its gate) from 12 to 6 px; the `PEAKS` ones keep
a track on each of the error map's few strongest peaks and follow the one the target track holds
(`ControllerConfig.peak_tracks`, docs/control.md "Peak tracks"); the `LEARNING` one lets the
predictor learn at test time, as the paper's agent does.

60-s sessions on tuning seeds 1000-1009 (outside the headline table's 0-19); the twin's truth
scores, nothing reads it while the sessions run. `--headline` runs the chosen variants on the
headline table's seeds 0-19 in every scenario instead, sessions in parallel (spawned workers),
with each cell's 95 % t interval and the table's own `ease_focus_pid` row (the default's
variant, read from `docs/results/episodes/`) beside it.

    .venv/bin/python benchmarks/measure_focus_measures.py --scenario office [--quick]
    .venv/bin/python benchmarks/measure_focus_measures.py --scenario office --variants confirm,takeover
    .venv/bin/python benchmarks/measure_focus_measures.py --headline --variants raw --workers 2
    .venv/bin/python benchmarks/measure_focus_measures.py --headline --variants row_slow --scenarios hard

Writes benchmarks/results/focus_measures-SCENARIO.json, or -headline.json with --headline
(-headline-hard.json with --scenarios hard)
(focus_tracks-... for the `TRACKS` variants alone, focus_restart-... for the `RESTARTS` ones,
focus_head-... for the `HEADS` ones, focus_appearance-... for the `APPEARANCES` ones,
focus_floor-... for the `FLOORS` ones, focus_gate-... for the `GATES` ones, focus_turn-... for
the `TURNS` ones, focus_rows-... for the `ROWS` one, focus_widths-... for the `WIDTHS` one,
focus_peaks-... for the `PEAKS` ones, focus_learning-... for the `LEARNING` one).
"""

from __future__ import annotations

import argparse
import functools
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import torch
from common import finish
from measure_lite0_focus_steering import summary
from tqdm import tqdm

from ease_agent import checkpoint
from ease_agent.checkpoint import AgentModel
from ease_agent.control.appearance import AppearanceConfig
from ease_agent.control.controller import EaseController
from ease_agent.control.head import HeadConfig
from ease_agent.control.peak_tracks import PeakTracksConfig
from ease_agent.control.target_depth import DepthConfig
from ease_agent.control.target_filter import TargetFilterConfig
from ease_agent.evaluation.episodes import ControllerPolicy, run_episodes
from ease_agent.evaluation.intervals import t_interval
from ease_agent.evaluation.policies import checkpoint_of, focus_controller, policy_model
from ease_agent.evaluation.store import EpisodeStore
from sim_twin.task.tracking import SESSION_STEPS

TUNING_SEEDS = tuple(range(1000, 1010))
HEADLINE_SEEDS = tuple(range(20))
SCENARIOS = ("room", "city", "urban", "office", "hard")
STORE = Path(__file__).parents[1] / "docs" / "results" / "episodes"

#: The measurement and track variants were measured before a lost track was restarted
#: (`restart_when_lost`, the default since): they keep it off, so they run as they were recorded.
BEFORE_RESTART = TargetFilterConfig(restart_when_lost=False)
MEASURES: dict[str, dict[str, object]] = {
    "raw": {"focus_measure": "raw", "focus_smoothing": 0.0, "target_filter": BEFORE_RESTART},
    "bands": {"focus_measure": "bands", "focus_smoothing": 0.0, "target_filter": BEFORE_RESTART},
    "smooth": {"focus_measure": "raw", "focus_smoothing": 0.7, "target_filter": BEFORE_RESTART},
    "bands_smooth": {"focus_measure": "bands", "focus_smoothing": 0.7, "target_filter": BEFORE_RESTART}}
#: How the Kalman track on the focus starts and changes hands (`TargetFilterConfig`), on the
#: default measurement: only on a focus that persists, refused focus taking over, both.
TRACKS: dict[str, dict[str, object]] = {
    "confirm": {"target_filter": TargetFilterConfig(confirm_after=5, restart_when_lost=False)},
    "takeover": {"target_filter": TargetFilterConfig(takeover_after=10, restart_when_lost=False)},
    "confirm_takeover": {"target_filter": TargetFilterConfig(confirm_after=5, takeover_after=10,
                                                             restart_when_lost=False)}}
#: A lost track restarted on the next focus (`restart_when_lost`), alone (the default now) and
#: with the take-over.
RESTARTS: dict[str, dict[str, object]] = {
    "restart": {"target_filter": TargetFilterConfig(restart_when_lost=True)},
    "restart_takeover": {"target_filter": TargetFilterConfig(restart_when_lost=True, takeover_after=10)}}
#: The camera head (`HeadConfig`), on the default measurement and track: held steady while the
#: base turns and jumping to face the tracked focus (`head`), or jumping only (`head_unsteady`).
HEADS: dict[str, dict[str, object]] = {
    "head": {"head": HeadConfig()},
    "head_unsteady": {"head": HeadConfig(stabilise=False)}}
#: The colour model as it was first measured and shipped: the running average of the track's colours
#: alone, none kept from the warm-up (`anchor` 0.5 is the default since). Every colour variant but
#: `appearance_anchor` was measured on it and runs on it, as recorded.
RUNNING_COLOURS = AppearanceConfig(anchor=0.0)
#: The error map's cells weighed by the tracked spot's colours (`ControllerConfig.appearance`),
#: on the default measurement and track: as first shipped, twice as strongly, learning a fifth as
#: fast, and with half the track's colours kept from the warm-up (`anchor`, the default now).
APPEARANCES: dict[str, dict[str, object]] = {
    "appearance": {"appearance": RUNNING_COLOURS},
    "appearance_strong": {"appearance": replace(RUNNING_COLOURS, strength=2.0)},
    "appearance_slow": {"appearance": replace(RUNNING_COLOURS, learning_rate=0.01)},
    "appearance_anchor": {"appearance": AppearanceConfig(anchor=0.5)}}
#: The colour model's weight as a floor for a measurement (`AppearanceConfig.measurement_floor`): a
#: focus on a cell of less than the view's colours is not taken, always or while the track is kept,
#: or one of less than twice them.
FLOORS: dict[str, dict[str, object]] = {
    "appearance_floor": {"appearance": replace(RUNNING_COLOURS, measurement_floor=1.0)},
    "appearance_floor_kept": {"appearance": replace(RUNNING_COLOURS, measurement_floor=1.0,
                                                    floor_while_lost=False)},
    "appearance_floor2": {"appearance": replace(RUNNING_COLOURS, measurement_floor=2.0)}}
#: The focus taken within the kept track's gate (`ControllerConfig.focus_in_gate`), on the default
#: measurement, track and colours: the strongest cell there, or scored with the motion prior.
GATES: dict[str, dict[str, object]] = {
    "gate_strongest": {"focus_in_gate": 0.0, "appearance": RUNNING_COLOURS},
    "gate_likeliest": {"focus_in_gate": 1.0, "appearance": RUNNING_COLOURS}}
#: The track moved by the base's turn for the coming frame (`ControllerConfig.turn_compensation`),
#: on the default measurement, track and colours: alone, and with a track whose motion changes
#: less readily (`acceleration_std_px` 150 against 400), which the compensation makes possible.
TURNS: dict[str, dict[str, object]] = {
    "turn": {"turn_compensation": True},
    "turn_inertial": {"turn_compensation": True,
                      "target_filter": TargetFilterConfig(acceleration_std_px=150.0)}}
#: The Kalman track's row slower to change its motion than its column (`row_acceleration_std_px`
#: 100 px/s^2 against 400), on the default measurement, track and colours: a passer-by nearer
#: than the target has their chest rows higher, and drags a track's row with them.
ROWS: dict[str, dict[str, object]] = {
    "row_slow": {"target_filter": TargetFilterConfig(row_acceleration_std_px=100.0)}}
#: The predictor learning at test time, as the paper's agent does (`checkpoint.load(learn=True)`),
#: on the default measurement, track and colours; each session starts from the shipped checkpoint.
LEARNING: dict[str, dict[str, object]] = {"learning": {}}
#: A narrower gate on the default measurement, track and colours: the measurement's noise halved
#: (`measurement_std_px` 6 against 12; a cell of the stride-16 map is 16 px, its rounding 4.6 px),
#: so a passer-by's error one or two cells from the track no longer passes for the target's.
WIDTHS: dict[str, dict[str, object]] = {
    "gate_narrow": {"target_filter": TargetFilterConfig(measurement_std_px=6.0)}}
#: Every variant but the `APPEARANCES` was measured before the colour model (`appearance`, the
#: default since): they run without it, as they were recorded.
BEFORE_APPEARANCE = {name: {"appearance": None, **options}
                     for name, options in (MEASURES | TRACKS | RESTARTS | HEADS).items()}
#: Every peak of the focus's error map tracked, the target's track taking only the peak assigned
#: to it (`ControllerConfig.peak_tracks`), on the default measurement, track and colours; a lost
#: track taking a claimed peak after 1.5 s (the default) or at once.
PEAKS: dict[str, dict[str, object]] = {
    "peaks": {"peak_tracks": PeakTracksConfig()},
    "peaks_claim_now": {"peak_tracks": PeakTracksConfig(claim_after=0)}}
#: The camera's depth beside its colour (`ControllerConfig.depth`), on the default measurement,
#: track and colours: none, the image alone (`no_depth`, the default before); a focus at another
#: distance than the target's refused and the PID on the depth's distance (`depth`), the focus the
#: strongest cell at the target's distance (`depth_prefer`), the PID on the depth's distance alone
#: with nothing refused (`depth_steer`, the default since; first measured as mode "refuse" with a
#: tolerance no distance exceeds, which takes the same decisions), the refusal alone
#: (`depth_gate`), the focus at the target's distance with the PID on the row's distance
#: (`depth_prefer_row`), or the default with a memory that learns only from measurements at the
#: target's distance (`depth_steer_near`), or the focus on the surface the track is on
#: (`depth_surface`: the cells at the target's distance only those of its connected surface;
#: `depth_surface_tight`: that surface within 0.3 m of the remembered distance, not 0.6).
DEPTHS: dict[str, dict[str, object]] = {
    "no_depth": {"depth": None},
    "depth": {"depth": DepthConfig(mode="refuse")},
    "depth_prefer": {"depth": DepthConfig(mode="prefer")},
    "depth_steer": {"depth": DepthConfig()},
    "depth_steer_near": {"depth": DepthConfig(learn_only_near=True)},
    "depth_gate": {"depth": DepthConfig(mode="refuse", steer=False)},
    "depth_prefer_row": {"depth": DepthConfig(mode="prefer", steer=False)},
    "depth_surface": {"depth": DepthConfig(mode="prefer", connected=True)},
    "depth_surface_tight": {"depth": DepthConfig(mode="prefer", connected=True, surface_tolerance_m=0.3)}}
#: Every variant but the `DEPTHS` was measured before the camera's depth (the default since):
#: they run without it, as they were recorded.
BEFORE_DEPTH = {name: {"depth": None, **options}
                for name, options in (BEFORE_APPEARANCE | APPEARANCES | FLOORS | GATES | TURNS | ROWS
                                      | LEARNING | WIDTHS | PEAKS).items()}
VARIANTS = BEFORE_DEPTH | DEPTHS


@functools.lru_cache(maxsize=1)
def shipped_model() -> AgentModel:
    """The shipped checkpoint, loaded once per process: it does not learn at test time
    (`checkpoint.load`'s default), so one model serves every session in turn."""
    return checkpoint.load(checkpoint_of("ease_focus_pid"), threads=1, backend="onnxruntime")


def focus_policy(variant: str) -> ControllerPolicy:
    """The focus-steered policy of `variant`; a `LEARNING` one on a fresh copy of the shipped
    checkpoint whose predictor learns (so call it once per session)."""
    config = replace(focus_controller(), **VARIANTS[variant])  # type: ignore[arg-type]
    model = shipped_model() if variant not in LEARNING else \
        checkpoint.load(checkpoint_of("ease_focus_pid"), learn=True, threads=1, backend="onnxruntime")
    return ControllerPolicy(f"ease_focus_pid ({variant})", EaseController(model, config))


def session(variant: str, scenario: str, seed: int) -> dict[str, object]:
    """One 60-s session of `variant` (in a spawned worker: its own twin, torch and model)."""
    torch.set_num_threads(1)
    trace = run_episodes(focus_policy(variant), scenario, [seed], max_steps=SESSION_STEPS)[0]
    return {"variant": variant, "scenario": scenario, "seed": seed, "AR": trace.score.reward,
            "kept": not trace.score.lost, "in_view": trace.in_view_share}


def cell(sessions: list[dict[str, object]]) -> dict[str, object]:
    ar = t_interval([float(s["AR"]) for s in sessions])  # type: ignore[arg-type]
    return {"AR": ar.as_dict(1), "kept": f"{sum(bool(s['kept']) for s in sessions)}/{len(sessions)}",
            "AR_each": [round(float(s["AR"]), 1) for s in sessions]}  # type: ignore[arg-type]


def default_variant() -> str:
    """The variant `ease_focus_pid` runs by default (the table's row)."""
    default = focus_controller()
    return next(name for name, options in VARIANTS.items()  # one that sets nothing names nothing
                if options and all(getattr(default, key) == value for key, value in options.items()))


def stored_row(scenario: str) -> list[dict[str, object]]:
    """The headline table's own `ease_focus_pid` sessions of this scenario (the default
    variant), each run with the shipped checkpoint and that measurement (the store's own check)."""
    store, model = EpisodeStore(STORE), policy_model("ease_focus_pid")
    keys = [("ease_focus_pid", scenario, seed, SESSION_STEPS) for seed in HEADLINE_SEEDS]
    if missing := [key for key in keys if not store.holds(key, model)]:
        raise SystemExit(f"{STORE} lacks {len(missing)} of the table's sessions with the shipped checkpoint "
                         "and the default focus measurement")
    return [store.get(key)["session"] for key in keys]


def headline(variants: list[str], workers: int, scenarios: tuple[str, ...] = SCENARIOS) -> dict[str, object]:
    jobs = [(v, scenario, seed) for v in variants for scenario in scenarios for seed in HEADLINE_SEEDS]
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        # A headline takes half an hour or more: a bar says how far it is (on stderr).
        done = list(tqdm(pool.map(session, *zip(*jobs, strict=True)), total=len(jobs), desc="sessions",
                         unit="session"))
    return headline_record(variants, done, scenarios)


def headline_record(variants: list[str], done: list[dict[str, object]],
                    scenarios: tuple[str, ...]) -> dict[str, object]:
    """The headline sessions `done` per scenario and variant, beside the table's own row."""
    record: dict[str, object] = {"seeds": list(HEADLINE_SEEDS), "frames": SESSION_STEPS}
    for scenario in scenarios:
        record[scenario] = {f"{default_variant()} (the table's ease_focus_pid)": cell(stored_row(scenario)),
                            **{v: cell([d for d in done if d["variant"] == v and d["scenario"] == scenario])
                               for v in variants}}
    return record


def family(variants: list[str]) -> str:
    """The results file's name: the track and head variants alone have their own."""
    groups = (("focus_tracks", TRACKS), ("focus_restart", RESTARTS), ("focus_head", HEADS),
              ("focus_appearance", APPEARANCES), ("focus_floor", FLOORS), ("focus_gate", GATES),
              ("focus_turn", TURNS), ("focus_rows", ROWS), ("focus_learning", LEARNING),
              ("focus_widths", WIDTHS), ("focus_peaks", PEAKS), ("focus_depth", DEPTHS))
    for name, group in groups:
        if set(variants) <= set(group):
            return name
    return "focus_measures"


def seed_range(text: str) -> tuple[int, ...]:
    """Seeds from "FIRST-LAST" (both included)."""
    first, _, last = text.partition("-")
    try:
        seeds = tuple(range(int(first), int(last or first) + 1))
    except ValueError:
        raise SystemExit(f"--seeds takes FIRST-LAST, e.g. 1000-1019; got {text!r}") from None
    if not seeds:
        raise SystemExit(f"--seeds {text!r} names no seed")
    return seeds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="office")
    parser.add_argument("--variants", default=",".join(MEASURES), help=f"from {', '.join(VARIANTS)}")
    parser.add_argument("--seeds", default=None,
                        help="tuning seeds as FIRST-LAST (default 1000-1009; hard's sessions spread so "
                             "widely that ten mis-ranked variants twice: screen on twenty)")
    parser.add_argument("--quick", action="store_true", help="one short session, nothing written")
    parser.add_argument("--headline", action="store_true", help="the headline table's seeds and scenarios")
    parser.add_argument("--workers", type=int, default=2, help="parallel sessions (--headline)")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS),
                        help="the headline's scenarios to run (--headline; default all)")
    args = parser.parse_args()
    variants = args.variants.split(",")
    if args.headline:
        scenarios = tuple(args.scenarios.split(","))
        if unknown := set(scenarios) - set(SCENARIOS):
            raise SystemExit(f"unknown scenario(s) {', '.join(sorted(unknown))}; "
                             f"choose from {', '.join(SCENARIOS)}")
        suffix = "" if scenarios == SCENARIOS else "-" + "-".join(scenarios)
        record = headline(variants, args.workers, scenarios)
        finish(f"{family(variants)}-headline{suffix}", record, quick=False)
        return
    torch.set_num_threads(1)
    tuning = seed_range(args.seeds) if args.seeds else TUNING_SEEDS
    frames, seeds = (300, tuning[:1]) if args.quick else (SESSION_STEPS, tuning)
    record: dict[str, object] = {"scenario": args.scenario, "seeds": list(seeds), "frames": frames}
    for name in variants:
        started = time.monotonic()
        if name in LEARNING:  # each session from the shipped checkpoint, not from the last one's learning
            traces = [run_episodes(focus_policy(name), args.scenario, [seed], max_steps=frames)[0]
                      for seed in seeds]
        else:
            traces = run_episodes(focus_policy(name), args.scenario, seeds, max_steps=frames)
        record[name] = {**summary(traces), "seconds": round(time.monotonic() - started)}
        print(name, record[name], flush=True)
    suffix = "" if seeds == TUNING_SEEDS or args.quick else f"-seeds{seeds[0]}-{seeds[-1]}"
    finish(f"{family(variants)}-{args.scenario}{suffix}", record, quick=args.quick)


if __name__ == "__main__":
    main()
