"""`ease eval`'s outputs: `results.json` (every figure, the configuration and the code version),
`report.md` with tables laid out like the paper's Tables I and II, and the plots (PNG)."""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import matplotlib

matplotlib.use("Agg")  # files only: no display here, and no GUI toolkit to import
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ease_agent.evaluation.episodes import EpisodeTrace  # noqa: E402
from ease_agent.evaluation.results import DETECTORS  # noqa: E402
from ease_agent.perception.boundaries import BoundaryDetector, DetectorConfig, detect  # noqa: E402
from firmware_bridge.version import code_version  # noqa: E402

PAPER_NOTE = ("The paper's numbers come from Unreal Engine environments; these come from the "
              "pybullet twin with the same protocol (AD-VAT episodes, GEBD tolerances), so compare "
              "the ordering of the rows, not the values.")


def write_results(out: Path, config: dict[str, Any], summary: dict[str, Any], details: dict[str, Any],
                  command: str, seconds: float) -> Path:
    record = {"command": command, "config": config, "code_version": code_version(),
              "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "seconds": round(seconds, 1),
              "machine": {"python": platform.python_version(), "platform": platform.platform()},
              "summary": summary, "details": details}
    path = out / "results.json"
    path.write_text(json.dumps(record, indent=2) + "\n")
    return path


def _cell(fig: dict[str, Any] | None, *keys: str, digits: int = 0) -> str:
    if fig is None:
        return "–"
    return " / ".join(f"{fig[k]:.{digits}f}" for k in keys)


def tables(details: dict[str, dict[str, dict[str, Any]]], scenarios: Sequence[str]) -> str:
    head = "| model | " + " | ".join(s.capitalize() for s in scenarios) + " |\n"
    rule = "|---|" + "---|" * len(scenarios) + "\n"
    tracking = "".join(f"| {p} | " + " | ".join(_cell(by.get(s), "AR_mean", "AL_mean") for s in scenarios)
                       + " |\n" for p, by in details.items())
    spread = "".join(f"| {p} | " + " | ".join(_cell(by.get(s), "AR_std", "AL_std") for s in scenarios)
                     + " |\n" for p, by in details.items())
    in_view = "".join(f"| {p} | " + " | ".join(_cell(by.get(s), "in_view", digits=2) for s in scenarios)
                      + " |\n" for p, by in details.items())
    seg_rows, f1_rows, summary_rows = "", "", ""
    for policy, by in details.items():
        if not all("segmentation" in fig for fig in by.values()):
            continue
        for detector in DETECTORS:
            segs = {s: by[s]["segmentation"][detector] for s in scenarios if s in by}
            seg_rows += f"| {policy} ({detector}) | " + " | ".join(
                f"{segs[s]['iou_hungarian']:.2f} / {segs[s]['acc_hungarian']:.2f} "
                f"({segs[s]['iou_positional']:.2f} / {segs[s]['acc_positional']:.2f})" if s in segs else "–"
                for s in scenarios) + " |\n"
            f1_rows += f"| {policy} ({detector}) | " + " | ".join(
                f"{segs[s]['f1_strict']:.2f} / {segs[s]['f1_relaxed']:.2f} "
                f"({segs[s]['predicted']:.1f} vs {segs[s]['ground_truth']:.1f})" if s in segs else "–"
                for s in scenarios) + " |\n"
        summary_rows += f"| {policy} | " + " | ".join(
            f"{by[s]['summaries']['per_event']:.2f} / {by[s]['summaries']['coverage']:.2f} / "
            f"{by[s]['summaries']['duplicates']:.1f}" if s in by else "–" for s in scenarios) + " |\n"
    return (
        "## Table II: active tracking, AR / AL (mean over episodes)\n\n" + head + rule + tracking
        + "\nStandard deviation, AR / AL:\n\n" + head + rule + spread
        + "\nShare of frames with the person in view (the paper's real-world tracking success):\n\n"
        + head + rule + in_view
        + "\n## Table I: segmentation, IoU / Acc, Hungarian matching (position-by-position matching in"
          " brackets)\n\n" + head + rule + seg_rows
        + "\n## Event boundaries: F1 strict (2 to 15 frames) / relaxed (15 to 45 frames), mean over the"
          " tolerances (predicted vs true boundaries per episode in brackets)\n\n" + head + rule + f1_rows
        + "\n## Keyframes: per true event / share of true events with one / duplicates per episode\n\n"
        + head + rule + summary_rows)


def write_report(out: Path, command: str, config: dict[str, Any], details: dict[str, Any],
                 plots: list[Path], seconds: float) -> Path:
    lines = [
        "# EASE evaluation in the twin\n",
        f"Command: `{command}`  \nCode version: `{code_version()}`  \nDate: {time.strftime('%Y-%m-%d')}"
        f"  \nEpisodes per policy and scenario: {config['episodes']} (seeds {config['seeds']}), at most "
        f"{config['max_steps']} steps each; took {seconds / 60:.1f} min.\n",
        PAPER_NOTE + "\n",
        "Policies: `ease`, `hybrid`, `supervised` are the trained checkpoints (their segmentation is "
        "perception's L_E stream under each detector: `entropy` is the paper's, `raw_peaks` and "
        "`mean_ratio` the baselines); `mil_pid` is OpenCV's MIL tracker initialised on the person's "
        "true box in the first frame plus a PID; `random` a uniformly random primitive; `oracle_pid` "
        "a PID on the twin's true bearing and distance (the upper bound).\n",
        tables(details, config["scenarios"]),
        "## Plots\n",
        *[f"![{p.stem}]({p.name})\n" for p in plots],
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


def entropy_curve(errors: list[float | None]) -> list[float | None]:
    detector = BoundaryDetector(DetectorConfig())
    curve: list[float | None] = []
    for frame, error in enumerate(errors):
        if error is None:
            curve.append(None)
            continue
        detector.update(error, frame)
        curve.append(detector.last_signal)
    return curve


def plot_entropy(trace: EpisodeTrace, path: Path) -> Path:
    assert trace.errors is not None
    curve = entropy_curve(trace.errors)
    frames = [k for k, v in enumerate(curve) if v is not None]
    fig, ax = plt.subplots(figsize=(10, 3.2))
    ax.plot(frames, [curve[k] for k in frames], color="tab:blue", lw=1, label="H_t (entropy of L_E, N = 30)")
    for k, frame in enumerate(trace.true_boundaries()):
        ax.axvline(frame, color="tab:green", lw=1.5, label="true boundary" if k == 0 else None)
    for k, boundary in enumerate(detect(trace.errors)):
        ax.axvline(boundary.frame, color="tab:red", ls="--", lw=1, label="predicted" if k == 0 else None)
    ax.set(xlabel="frame", ylabel="H_t", title=f"{trace.policy}, {trace.scenario}, seed {trace.seed}")
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def plot_trajectories(traces: Sequence[EpisodeTrace], path: Path) -> Path:
    fig, axes = plt.subplots(1, len(traces), figsize=(3.2 * len(traces), 3.4), squeeze=False)
    for ax, trace in zip(axes[0], traces, strict=True):
        robot, target = np.array(trace.robot), np.array(trace.target)
        ax.plot(target[:, 0], target[:, 1], color="tab:orange", lw=1.2, label="person")
        ax.plot(robot[:, 0], robot[:, 1], color="tab:blue", lw=1.2, label="robot")
        ax.scatter([robot[0, 0], target[0, 0]], [robot[0, 1], target[0, 1]], c=["tab:blue", "tab:orange"],
                   s=15)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{trace.policy}: AR {trace.score.reward:.0f}", fontsize=9)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{traces[0].scenario}, seed {traces[0].seed} (dots: start)", fontsize=10)
    return _save(fig, path)


def plot_ar(details: dict[str, dict[str, dict[str, Any]]], scenarios: Sequence[str], path: Path) -> Path:
    policies = list(details)
    width = 0.8 / len(scenarios)
    fig, ax = plt.subplots(figsize=(1.4 * len(policies) + 2, 3.4))
    for k, scenario in enumerate(scenarios):
        means = [details[p][scenario]["AR_mean"] if scenario in details[p] else 0.0 for p in policies]
        spread = [details[p][scenario]["AR_std"] if scenario in details[p] else 0.0 for p in policies]
        ax.bar(np.arange(len(policies)) + k * width, means, width, yerr=spread, capsize=2, label=scenario)
    ax.set_xticks(np.arange(len(policies)) + width * (len(scenarios) - 1) / 2, policies, fontsize=8)
    ax.axhline(0, color="black", lw=0.6)
    ax.set(ylabel="AR (mean, std)", title="Accumulated reward per policy and scenario")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_keyframes(trace: EpisodeTrace, path: Path, most: int = 8) -> Path | None:
    jpegs = (trace.keyframe_jpegs or [])[:most]
    if not jpegs:
        return None
    images = [cv2.cvtColor(cv2.imdecode(np.frombuffer(j, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
              for j in jpegs]
    fig, axes = plt.subplots(1, len(images), figsize=(1.8 * len(images), 2.2), squeeze=False)
    for ax, image, frame in zip(axes[0], images, trace.keyframes or [], strict=False):
        ax.imshow(image)
        ax.set_title(f"frame {frame}", fontsize=8)
        ax.axis("off")
    fig.suptitle(f"Keyframes: {trace.policy}, {trace.scenario}, seed {trace.seed}", fontsize=10)
    return _save(fig, path)


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plots(traces: Sequence[EpisodeTrace], details: dict[str, Any], scenarios: Sequence[str],
          out: Path) -> list[Path]:
    """The four plots, from the first episode of the first scenario (and of the first policy with
    a segmentation signal)."""
    first_scenario, first_seed = traces[0].scenario, traces[0].seed
    same_episode = [t for t in traces if t.scenario == first_scenario and t.seed == first_seed]
    made = [plot_ar(details, scenarios, out / "ar.png"),
            plot_trajectories(same_episode, out / "trajectories.png")]
    learned = next((t for t in same_episode if t.errors is not None), None)
    if learned is not None:
        made.append(plot_entropy(learned, out / "entropy.png"))
        strip = plot_keyframes(learned, out / "keyframes.png")
        if strip is not None:
            made.append(strip)
    return made
