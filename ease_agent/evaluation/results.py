"""From episode traces to the figures `ease eval` reports: tracking (AD-VAT) for every policy,
and for every policy with a segmentation signal the boundary, segmentation and summary scores of
each detector on its L_E stream. Per-episode scores are averaged over the episodes."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from typing import Any

from ease_agent.evaluation.boundaries import RELAXED, STRICT, match, mean_over
from ease_agent.evaluation.episodes import EpisodeTrace
from ease_agent.evaluation.segmentation import MATCHINGS, score
from ease_agent.evaluation.summaries import summary_score
from ease_agent.evaluation.tracking import summarise
from ease_agent.perception.boundaries import DetectorConfig, detect

#: The paper's detector first; the other two are the perception issue's baselines.
DETECTORS = ("entropy", "raw_peaks", "mean_ratio")


def _mean(values: Sequence[float]) -> float:
    return statistics.fmean(values) if values else 0.0


def segmentation_figures(trace: EpisodeTrace, detector: str) -> dict[str, Any]:
    """Boundary P/R/F1 (per tolerance and averaged over each range) and IoU/accuracy under both
    matchings, for one detector on one episode."""
    assert trace.errors is not None
    predicted = [b.frame for b in detect(trace.errors, DetectorConfig(kind=detector))]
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


def figures(traces: Sequence[EpisodeTrace]) -> dict[str, Any]:
    """All figures of one policy in one scenario."""
    tracking = summarise([t.score for t in traces])
    out: dict[str, Any] = {
        "AR_mean": tracking.ar_mean, "AR_std": tracking.ar_std, "AL_mean": tracking.al_mean,
        "AL_std": tracking.al_std, "in_view": _mean([t.in_view_share for t in traces]),
        "episodes": len(traces),
        "per_episode": [{"seed": t.seed, "AR": t.score.reward, "AL": t.score.length, "lost": t.score.lost,
                         "in_view": t.in_view_share} for t in traces],
    }
    if all(t.errors is not None for t in traces):
        out["segmentation"] = {d: _average([segmentation_figures(t, d) for t in traces]) for d in DETECTORS}
        out["summaries"] = _average([keyframe_figures(t) for t in traces])
    return out


def summary(details: dict[str, dict[str, dict[str, Any]]]) -> dict[str, Any]:
    """The headline figures (`ease eval --json`): tracking for all, the paper's detector with
    Hungarian matching where the policy has a segmentation signal."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for policy, scenarios in details.items():
        for scenario, fig in scenarios.items():
            row = {k: round(fig[k], 3) for k in ("AR_mean", "AR_std", "AL_mean", "AL_std", "in_view")}
            if "segmentation" in fig:
                seg = fig["segmentation"]["entropy"]
                row |= {"f1_strict": round(seg["f1_strict"], 3), "f1_relaxed": round(seg["f1_relaxed"], 3),
                        "iou": round(seg["iou_hungarian"], 3), "acc": round(seg["acc_hungarian"], 3)}
            row["episodes"] = fig["episodes"]
            out.setdefault(policy, {})[scenario] = row
    return {"policies": out}


def group(traces: Sequence[EpisodeTrace]) -> dict[str, dict[str, list[EpisodeTrace]]]:
    grouped: dict[str, dict[str, list[EpisodeTrace]]] = {}
    for trace in traces:
        grouped.setdefault(trace.policy, {}).setdefault(trace.scenario, []).append(trace)
    return grouped
