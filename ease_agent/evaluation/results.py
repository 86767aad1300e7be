"""From episode traces to the figures `ease eval` reports: tracking (AD-VAT's rule) over each
horizon for every policy, with intervals, and for every policy with a segmentation signal the
boundary, segmentation and summary scores of each detector on its L_E stream (averaged over the
episodes, over the whole episode)."""

from __future__ import annotations

import base64
import json
import statistics
from collections.abc import Sequence
from typing import Any

from ease_agent.evaluation.boundary_scores import RELAXED, STRICT, match, mean_over
from ease_agent.evaluation.episodes import EpisodeTrace
from ease_agent.evaluation.intervals import t_interval, wilson_interval
from ease_agent.evaluation.segmentation import MATCHINGS, score, segments
from ease_agent.evaluation.summary_scores import summary_score
from ease_agent.perception.boundaries import DetectorConfig, detect
from sim_twin.task.tracking import (
    EpisodeScore,
    Horizon,
    in_view_share,
    kept_to_the_end,
    prefix_score,
    survival,
)

#: The paper's detector first; then the perception issue's baselines on the same L_E (peaks of
#: the raw error, and the running-mean ratio rule), and a detector that ignores the video.
DETECTORS = ("entropy", "raw_peaks", "mean_ratio", "fixed_interval")
#: The tracking figures, each a mean with its interval; `kept` is a share with its own.
MEANS = ("AR", "AL", "in_view")


def _mean(values: Sequence[float]) -> float:
    return statistics.fmean(values) if values else 0.0


def fixed_interval_boundaries(truth: Sequence[int], length: int) -> list[int]:
    """A boundary every L frames, L the episode's mean true segment length: as many segments as
    the truth, all of one length. It ignores the video and knows how many events there are, so a
    detector on L_E has to beat it to show it sees events at all."""
    count = len(segments(truth, length))
    return [round(k * length / count) for k in range(1, count)]


def predicted_boundaries(trace: EpisodeTrace, detector: str) -> list[int]:
    if detector == "fixed_interval":
        return fixed_interval_boundaries(trace.true_boundaries(), trace.frames)
    assert trace.errors is not None
    return [b.frame for b in detect(trace.errors, DetectorConfig(kind=detector))]


def segmentation_figures(trace: EpisodeTrace, detector: str) -> dict[str, Any]:
    """Boundary P/R/F1 (per tolerance and averaged over each range) and IoU/accuracy under both
    matchings, for one detector on one episode."""
    predicted = predicted_boundaries(trace, detector)
    truth = trace.true_boundaries()
    figures: dict[str, Any] = {"predicted": len(predicted), "ground_truth": len(truth)}
    for label, tolerances in (("strict", STRICT), ("relaxed", RELAXED)):
        averaged = mean_over(predicted, truth, tolerances)
        figures[f"precision_{label}"] = averaged.precision
        figures[f"recall_{label}"] = averaged.recall
        figures[f"f1_{label}"] = averaged.f1
        figures[f"f1_{label}_by_tolerance"] = {t: match(predicted, truth, t).f1 for t in tolerances}
    for matching in MATCHINGS:
        scored = score(predicted, truth, trace.frames, matching)
        figures[f"iou_{matching}"], figures[f"acc_{matching}"] = scored.iou, scored.accuracy
    return figures


def keyframe_figures(trace: EpisodeTrace) -> dict[str, float]:
    assert trace.keyframes is not None
    scored = summary_score(trace.keyframes, trace.true_boundaries(), trace.frames)
    return {"keyframes": len(trace.keyframes), "per_event": scored.per_event, "coverage": scored.coverage,
            "duplicates": scored.duplicates}


def _average(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The mean of each figure over episodes (dicts of figures averaged key by key)."""
    out: dict[str, Any] = {}
    for key, first in rows[0].items():
        if isinstance(first, dict):
            out[key] = _average([row[key] for row in rows])
        else:
            out[key] = _mean([float(row[key]) for row in rows])
    return out


def horizon_score(trace: EpisodeTrace, steps: int) -> tuple[EpisodeScore, float]:
    """The episode's score over its first `steps` steps, and the share of the frames those steps
    produced with the person in view."""
    scored = prefix_score(trace.rewards, steps)
    return scored, in_view_share(trace.in_view[1:scored.length + 1])


#: A detailed record keeps every PATH_STRIDE-th point of the robot's and the person's paths
#: (the trajectories plot) and at most KEYFRAMES_KEPT keyframes (the keyframes plot).
PATH_STRIDE = 5
KEYFRAMES_KEPT = 8


def _rounded(value: Any, digits: int = 4) -> Any:
    """Floats rounded, in any nesting of dicts and lists: a record a quarter the size."""
    if isinstance(value, float):
        return round(value, digits)
    if isinstance(value, dict):
        return {k: _rounded(v, digits) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_rounded(v, digits) for v in value]
    return value


def episode_record(trace: EpisodeTrace, horizons: Sequence[Horizon], frames: int, code_version: str,
                   detail: bool = False, model: str | None = None) -> dict[str, Any]:
    """One episode's figures, as the store keeps them (`store.py`): its key (policy, scenario,
    seed and the run's `frames`), per horizon AR, AL, lost, kept and in view, and for a policy
    with a segmentation signal every detector's scores and the keyframe summary. `detail` adds
    what the plots draw: the paths, and L_E, the true boundaries and the first keyframes. `model`:
    the model a learned policy ran (`policies.policy_model`)."""
    record: dict[str, Any] = {"policy": trace.policy, "scenario": trace.scenario, "seed": trace.seed,
                              "frames": frames, "code_version": code_version, "seconds": trace.seconds}
    if model is not None:
        record["checkpoint"] = model
    for horizon in horizons:
        scored, in_view = horizon_score(trace, horizon.steps)
        record[horizon.name] = {"AR": scored.reward, "AL": scored.length, "lost": scored.lost,
                                "kept": kept_to_the_end(scored, horizon.steps), "in_view": in_view}
    if trace.errors is not None:
        record["segmentation"] = {d: segmentation_figures(trace, d) for d in DETECTORS}
        record["summaries"] = keyframe_figures(trace)
    if detail:
        record["path"] = {"robot": [list(p[:2]) for p in trace.robot[::PATH_STRIDE]],
                          "target": [list(p[:2]) for p in trace.target[::PATH_STRIDE]]}
        if trace.errors is not None:
            record["signals"] = {
                "errors": trace.errors, "true_boundaries": trace.true_boundaries(),
                "keyframes": (trace.keyframes or [])[:KEYFRAMES_KEPT],
                "keyframe_jpegs": [base64.b64encode(j).decode() for j in
                                   (trace.keyframe_jpegs or [])[:KEYFRAMES_KEPT]]}
    # Through JSON and back: a record just made is what a record read from the store is (the
    # tolerances' float keys become text in both).
    return json.loads(json.dumps(_rounded(record)))


def _score(record: dict[str, Any], horizon: str) -> EpisodeScore:
    figures = record[horizon]
    return EpisodeScore(figures["AR"], figures["AL"], figures["lost"])


def tracking_figures(records: Sequence[dict[str, Any]], horizon: Horizon) -> dict[str, Any]:
    """AR, AL and the in-view share (mean, standard deviation, t interval), the share kept to the
    end (Wilson interval) and the survival curve, over one horizon."""
    scores = [_score(r, horizon.name) for r in records]
    values = {"AR": [s.reward for s in scores], "AL": [float(s.length) for s in scores],
              "in_view": [r[horizon.name]["in_view"] for r in records]}
    # What any episode can score over the horizon: the reward per step lies in [-1, 1].
    bounds = {"AR": (-horizon.steps, horizon.steps), "AL": (0, horizon.steps), "in_view": (0, 1)}
    kept = sum(kept_to_the_end(s, horizon.steps) for s in scores)
    curve = survival(scores, horizon.steps)
    # Only where the curve steps down (it starts at 1 at step 0): 1801 points say no more.
    changes = [k for k in range(1, len(curve)) if curve[k] != curve[k - 1]]
    return {"steps": horizon.steps, **{name: t_interval(values[name], bounds=bounds[name]).as_dict()
                                       for name in MEANS},
            "kept": wilson_interval(kept, len(records)).as_dict(),
            "survival": {"step": [0, *changes], "share": [curve[0], *(curve[k] for k in changes)]}}


def figures(records: Sequence[dict[str, Any]], horizons: Sequence[Horizon]) -> dict[str, Any]:
    """All figures of one policy in one scenario, from its episodes' records."""
    out: dict[str, Any] = {"episodes": len(records),
                           "horizons": {h.name: tracking_figures(records, h) for h in horizons},
                           "per_episode": [{"seed": r["seed"], **{h.name: r[h.name] for h in horizons}}
                                           for r in records]}
    if all("segmentation" in r for r in records):
        out["segmentation"] = {d: _average([r["segmentation"][d] for r in records]) for d in DETECTORS}
        out["summaries"] = _average([r["summaries"] for r in records])
    return out


def summary(details: dict[str, dict[str, dict[str, Any]]]) -> dict[str, Any]:
    """The headline figures (`ease eval --json`): tracking over each horizon for all (without the
    survival curve), the paper's detector with Hungarian matching where the policy has a
    segmentation signal, and beside it the fixed-interval detector it has to beat."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for policy, scenarios in details.items():
        for scenario, fig in scenarios.items():
            row: dict[str, Any] = {"episodes": fig["episodes"]}
            for name, horizon in fig["horizons"].items():
                row[name] = {k: v for k, v in horizon.items() if k != "survival"}
            if "segmentation" in fig:
                seg, fixed = fig["segmentation"]["entropy"], fig["segmentation"]["fixed_interval"]
                row |= {"f1_strict": round(seg["f1_strict"], 3), "f1_relaxed": round(seg["f1_relaxed"], 3),
                        "iou": round(seg["iou_hungarian"], 3), "acc": round(seg["acc_hungarian"], 3),
                        "iou_fixed_interval": round(fixed["iou_hungarian"], 3),
                        "acc_fixed_interval": round(fixed["acc_hungarian"], 3)}
            out.setdefault(policy, {})[scenario] = row
    return {"policies": out}


def group(records: Sequence[dict[str, Any]]) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """Records by policy, then scenario, in the order given."""
    grouped: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for record in records:
        grouped.setdefault(record["policy"], {}).setdefault(record["scenario"], []).append(record)
    return grouped
