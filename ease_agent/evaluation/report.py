"""`ease eval`'s outputs: `results.json` (every figure, the configuration and the code version),
`report.md` with tables laid out like the paper's Tables I and II, and the plots (PNG)."""

from __future__ import annotations

import base64
import json
import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import cv2
import matplotlib

matplotlib.use("Agg")  # files only: no display here, and no GUI toolkit to import
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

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


#: Figures per policy, then scenario (`results.figures`).
Details = dict[str, dict[str, dict[str, Any]]]
#: One episode's figures (`results.episode_record`).
Record = dict[str, Any]
HORIZON_TITLES = {"session": "the whole session",
                  "advat": "AD-VAT's protocol, the first steps of the same runs"}


def _number(value: float | None, digits: int) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _mean_cell(estimate: dict[str, Any], digits: int) -> str:
    """mean ± standard deviation [95 % interval]."""
    text = _number(estimate["mean"], digits)
    if estimate["std"] is not None:
        text += f" ± {_number(estimate['std'], digits)}"
    if estimate["ci95"] is not None:
        low, high = estimate["ci95"]
        text += f" [{_number(low, digits)}, {_number(high, digits)}]"
    return text


def _share_cell(share: dict[str, Any], episodes: int) -> str:
    low, high = share["ci95"]
    return f"{share['share']:.2f} [{low:.2f}, {high:.2f}] ({share['count']}/{episodes})"


def horizon_table(details: Details, scenarios: Sequence[str], horizon: str) -> str:
    """One row per policy and scenario: AR, AL, kept to the end, in view, each with its interval."""
    rows = ""
    for policy, by in details.items():
        for scenario in scenarios:
            if scenario not in by:
                continue
            fig = by[scenario]["horizons"][horizon]
            kept = _share_cell(fig["kept"], by[scenario]["episodes"])
            rows += (f"| {policy} | {scenario} | {_mean_cell(fig['AR'], 0)} | {_mean_cell(fig['AL'], 0)} | "
                     f"{kept} | {_mean_cell(fig['in_view'], 2)} |\n")
    return ("| policy | scenario | AR | AL | kept to the end | in view |\n|---|---|---|---|---|---|\n" + rows)


def _grid(rows: dict[str, dict[str, dict[str, Any]]], scenarios: Sequence[str],
          cell: Callable[[dict[str, Any]], str]) -> str:
    """The paper's layout: a row per name (a policy, or a policy and detector), a column per scenario."""
    head = "| model | " + " | ".join(s.capitalize() for s in scenarios) + " |\n"
    rule = "|---|" + "---|" * len(scenarios) + "\n"
    body = "".join(f"| {name} | " + " | ".join(cell(by[s]) if s in by else "–" for s in scenarios) + " |\n"
                   for name, by in rows.items())
    return head + rule + body


def _segmentation_cell(seg: dict[str, Any]) -> str:
    return (f"{seg['iou_hungarian']:.2f} / {seg['acc_hungarian']:.2f} "
            f"({seg['iou_positional']:.2f} / {seg['acc_positional']:.2f})")


def _boundary_cell(seg: dict[str, Any]) -> str:
    return (f"{seg['f1_strict']:.2f} / {seg['f1_relaxed']:.2f} "
            f"({seg['predicted']:.1f} vs {seg['ground_truth']:.1f})")


def _summary_cell(fig: dict[str, Any]) -> str:
    summary = fig["summaries"]
    return f"{summary['per_event']:.2f} / {summary['coverage']:.2f} / {summary['duplicates']:.1f}"


def _advat_cell(fig: dict[str, Any]) -> str:
    advat = fig["horizons"]["advat"]
    return f"{advat['AR']['mean']:.0f} / {advat['AL']['mean']:.0f}"


def _glance_cell(fig: dict[str, Any]) -> str:
    session = fig["horizons"]["session"]
    ar, kept = session["AR"], session["kept"]
    interval = f" [{ar['ci95'][0]:.0f}, {ar['ci95'][1]:.0f}]" if ar["ci95"] else ""
    return f"{ar['mean']:.0f}{interval} · {kept['count']}/{fig['episodes']}"


def glance(details: Details, scenarios: Sequence[str]) -> str:
    """The headline in one grid: per policy and scenario, the session's AR [95 % interval] and
    the episodes kept to the end (what the README shows)."""
    return _grid(details, scenarios, _glance_cell)


def tables(details: Details, scenarios: Sequence[str]) -> str:
    first = next(iter(next(iter(details.values())).values()))["horizons"]
    steps = {name: fig["steps"] for name, fig in first.items()}
    learned = {p: by for p, by in details.items() if all("segmentation" in fig for fig in by.values())}
    # One row per learned policy and detector, each cell that detector's figures.
    by_detector = {f"{p} ({d})": {s: fig["segmentation"][d] for s, fig in by.items()}
                   for p, by in learned.items() for d in DETECTORS}
    session = (f"## Headline: {HORIZON_TITLES['session']} ({steps['session']} steps of one camera frame, "
               f"{steps['session'] / 30:.0f} s)\n\n{INTERVALS_NOTE}\n\n")
    same = ("The runs are no longer than AD-VAT's 500 steps, so this horizon is the whole run too.\n\n"
            if steps["advat"] == steps["session"] else "")
    sections = [
        "## At a glance: the session's AR [95 % t interval] · episodes kept to the end\n\n"
        + glance(details, scenarios),
        session + horizon_table(details, scenarios, "session"),
        f"## {HORIZON_TITLES['advat']} ({steps['advat']})\n\n{same}"
        + horizon_table(details, scenarios, "advat"),
        f"## Table II: active tracking over AD-VAT's {steps['advat']} steps, AR / AL (mean over episodes)"
        "\n\n" + _grid(details, scenarios, _advat_cell),
    ]
    if not learned:
        return "\n".join([*sections, "No learned policy (with a segmentation signal) ran: no Table I.\n"])
    sections += [
        "## Table I: segmentation over the whole episode, IoU / Acc, Hungarian matching (position-by-position"
        f" matching in brackets)\n\n{DETECTORS_NOTE}\n\n" + _grid(by_detector, scenarios, _segmentation_cell),
        "## Event boundaries: F1 strict (2 to 15 frames) / relaxed (15 to 45 frames), mean over the"
        " tolerances (predicted vs true boundaries per episode in brackets)\n\n"
        + _grid(by_detector, scenarios, _boundary_cell),
        "## Keyframes: per true event / share of true events with one / duplicates per episode\n\n"
        + _grid(learned, scenarios, _summary_cell),
    ]
    return "\n".join(sections)


INTERVALS_NOTE = (
    "Each figure is mean ± sample standard deviation [95 % Student t interval] over the episodes; "
    "kept to the end is the share of episodes that ran the whole horizon without the target being "
    "lost [95 % Wilson interval] (count / episodes). AD-VAT's figures below come from the first steps "
    "of these same runs: the lost rule looks only at the past, so they equal separate episodes of "
    "that length. The survival plot shows, per step, the share of episodes still tracking.")
DETECTORS_NOTE = (
    "`entropy` is the paper's detector (H_t of L_E over 30 frames); `raw_peaks` (peaks of L_E itself) "
    "and `mean_ratio` (L_E above 1.5 times its running mean) the perception baselines on the same "
    "stream; `fixed_interval` ignores the video: a boundary every L frames, L the episode's mean true "
    "segment length (it knows how many events there are). A detector that does not beat "
    "`fixed_interval` has not shown that it sees events.")


def _took(config: dict[str, Any], seconds: float) -> str:
    """How long: this sitting, and where episodes came from earlier sittings, all the episodes'
    own time (summed over workers)."""
    text = f"this sitting took {seconds / 60:.1f} min"
    if config.get("resumed_episodes"):
        text += (f" ({config['resumed_episodes']} episodes held from earlier sittings; all episodes "
                 f"together ran {config['episode_seconds'] / 3600:.1f} core-hours)")
    return text


def write_report(out: Path, command: str, config: dict[str, Any], details: dict[str, Any],
                 plots: list[Path], seconds: float) -> Path:
    lines = [
        "# EASE evaluation in the twin\n",
        f"Command: `{command}`  \n"
        f"Code version: `{', '.join(config.get('code_versions') or [code_version()])}`"
        f"  \nDate: {time.strftime('%Y-%m-%d')}"
        f"  \nEpisodes per policy and scenario: {config['episodes']} (seeds {config['seeds']}, the same for "
        f"every policy), at most {config['frames']} steps each (AD-VAT's score over the first "
        f"{config['horizons']['advat']}); {_took(config, seconds)}.\n",
        PAPER_NOTE + "\n",
        "Policies: `ease`, `hybrid`, `supervised` are the trained checkpoints (their segmentation is "
        "perception's L_E stream under each detector); `ease_focus_pid` is the `ease` checkpoint's "
        "perception with a PID on its own focus point instead of its policy (what `ease sim` steers "
        "by); `mil_pid` is OpenCV's MIL tracker initialised on the person's true box in the first frame "
        "plus a PID; `hog_pid` OpenCV's HOG people detector on "
        "every frame plus the same PID, with no ground truth at all; `random` a uniformly random "
        "primitive; `stop` never moves; `oracle_pid` a PID on the twin's true bearing and distance "
        "(the upper bound).\n",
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


def plot_entropy(record: Record, path: Path) -> Path:
    """H_t of one episode's L_E, with the true and the predicted boundaries (a detailed record)."""
    signals = record["signals"]
    errors = signals["errors"]
    curve = entropy_curve(errors)
    frames = [k for k, v in enumerate(curve) if v is not None]
    fig, ax = plt.subplots(figsize=(10, 3.2))
    ax.plot(frames, [curve[k] for k in frames], color="tab:blue", lw=1, label="H_t (entropy of L_E, N = 30)")
    for k, frame in enumerate(signals["true_boundaries"]):
        ax.axvline(frame, color="tab:green", lw=1.5, label="true boundary" if k == 0 else None)
    for k, boundary in enumerate(detect(errors)):
        ax.axvline(boundary.frame, color="tab:red", ls="--", lw=1, label="predicted" if k == 0 else None)
    ax.set(xlabel="frame", ylabel="H_t",
           title=f"{record['policy']}, {record['scenario']}, seed {record['seed']}")
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def plot_trajectories(records: Sequence[Record], path: Path) -> Path:
    """Robot and person paths, one row per scenario and one column per policy (detailed records:
    each scenario's first episode)."""
    scenarios = list(dict.fromkeys(r["scenario"] for r in records))
    policies = list(dict.fromkeys(r["policy"] for r in records))
    fig, axes = plt.subplots(len(scenarios), len(policies), figsize=(2.4 * len(policies) + 0.6,
                                                                     2.5 * len(scenarios) + 0.6),
                             squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for record in records:
        ax = axes[scenarios.index(record["scenario"])][policies.index(record["policy"])]
        ax.axis("on")
        robot, target = np.array(record["path"]["robot"]), np.array(record["path"]["target"])
        ax.plot(target[:, 0], target[:, 1], color="tab:orange", lw=1.0, label="person")
        ax.plot(robot[:, 0], robot[:, 1], color="tab:blue", lw=1.0, label="robot")
        ax.scatter([robot[0, 0], target[0, 0]], [robot[0, 1], target[0, 1]], c=["tab:blue", "tab:orange"],
                   s=12)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=6)
        session = record["session"]
        ax.set_title(f"{record['policy']} · {record['scenario']} s{record['seed']}\n"
                     f"AR {session['AR']:.0f}, AL {session['AL']}", fontsize=7)
    axes[0][0].legend(fontsize=6)
    fig.suptitle("Paths of each scenario's first episode (dots: start)", fontsize=10)
    return _save(fig, path)


def plot_ar(details: Details, scenarios: Sequence[str], path: Path) -> Path:
    """The session's AR per policy and scenario, with its 95 % interval."""
    policies = list(details)
    width = 0.8 / len(scenarios)
    fig, ax = plt.subplots(figsize=(1.4 * len(policies) + 2, 3.4))
    for k, scenario in enumerate(scenarios):
        ar = [details[p][scenario]["horizons"]["session"]["AR"] if scenario in details[p] else None
              for p in policies]
        means = [a["mean"] if a else 0.0 for a in ar]
        spread = np.array([[a["mean"] - a["ci95"][0], a["ci95"][1] - a["mean"]] if a and a["ci95"] else [0, 0]
                           for a in ar]).T
        ax.bar(np.arange(len(policies)) + k * width, means, width, yerr=spread, capsize=2, label=scenario)
    ax.set_xticks(np.arange(len(policies)) + width * (len(scenarios) - 1) / 2, policies, fontsize=8)
    ax.axhline(0, color="black", lw=0.6)
    ax.set(ylabel="AR (mean, 95 % interval)", title="Accumulated reward over the whole session")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_survival(details: Details, scenarios: Sequence[str], path: Path) -> Path:
    """Per scenario, the share of episodes still tracking at each step, one line per policy."""
    fig, axes = plt.subplots(1, len(scenarios), figsize=(max(6.5, 4.2 * len(scenarios)), 3.6), squeeze=False)
    for ax, scenario in zip(axes[0], scenarios, strict=True):
        steps = 0
        for k, (policy, by) in enumerate(details.items()):
            if scenario not in by:
                continue
            horizon = by[scenario]["horizons"]["session"]
            steps = horizon["steps"]
            curve = horizon["survival"]
            # A step function: each share holds until the next change, and to the horizon.
            # Each line thinner than the one before, so curves that coincide (often at 1) all show.
            ax.step([*curve["step"], steps], [*curve["share"], curve["share"][-1]], where="post",
                    label=policy, lw=max(0.8, 3.0 - 0.5 * k))
        advat = next(iter(details.values()))[scenario]["horizons"]["advat"]["steps"]
        if advat < steps:
            ax.axvline(advat, color="grey", ls=":", lw=1)
        ax.set(xlabel="step (camera frame)", ylabel="share still tracking", ylim=(-0.03, 1.03),
               xlim=(0, steps), title=scenario)
    axes[0][-1].legend(fontsize=7, loc="lower left")
    fig.suptitle("Episodes not yet lost by AD-VAT's rule (dotted: its 500 steps)", fontsize=10)
    return _save(fig, path)


def plot_keyframes(record: Record, path: Path) -> Path | None:
    signals = record["signals"]
    jpegs = [base64.b64decode(j) for j in signals["keyframe_jpegs"]]
    if not jpegs:
        return None
    images = [cv2.cvtColor(cv2.imdecode(np.frombuffer(j, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
              for j in jpegs]
    fig, axes = plt.subplots(1, len(images), figsize=(1.8 * len(images), 2.2), squeeze=False)
    for ax, image, frame in zip(axes[0], images, signals["keyframes"], strict=False):
        ax.imshow(image)
        ax.set_title(f"frame {frame}", fontsize=8)
        ax.axis("off")
    fig.suptitle(f"Keyframes: {record['policy']}, {record['scenario']}, seed {record['seed']}", fontsize=10)
    return _save(fig, path)


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plots(records: Sequence[Record], details: dict[str, Any], scenarios: Sequence[str],
          out: Path) -> list[Path]:
    """The plots: AR and survival over every episode; trajectories from the detailed records
    (each scenario's first episode), H_t and keyframes from the first detailed record with a
    segmentation signal."""
    detailed = [r for r in records if "path" in r]
    made = [plot_ar(details, scenarios, out / "ar.png"),
            plot_survival(details, scenarios, out / "survival.png")]
    if detailed:
        made.append(plot_trajectories(detailed, out / "trajectories.png"))
    learned = next((r for r in detailed if "signals" in r), None)
    if learned is not None:
        made.append(plot_entropy(learned, out / "entropy.png"))
        strip = plot_keyframes(learned, out / "keyframes.png")
        if strip is not None:
            made.append(strip)
    return made
