"""`ease eval`: score policies by the paper's protocol in the twin and write a report."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ease_cli.options import BusOptions, UsageError, scenario_file


def _names(text: str) -> tuple[str, ...]:
    names = tuple(part.strip() for part in text.split(",") if part.strip())
    if not names:
        raise argparse.ArgumentTypeError("give at least one name, comma-separated")
    return names


def _checkpoint(text: str) -> tuple[str, Path]:
    name, sep, path = text.partition("=")
    if not sep or not path:
        raise argparse.ArgumentTypeError(
            f"a checkpoint is VARIANT=PATH, like ease=runs/x/agent.pt, not {text!r}")
    return name, Path(path)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ease_agent.evaluation.policies import POLICIES
    from sim_twin.task.tracking import MAX_STEPS, SESSION_STEPS

    parser.add_argument("--policies", type=_names, default=POLICIES, metavar="A,B",
                        help=f"comma-separated, from {', '.join(POLICIES)} (default: all of these)")
    parser.add_argument("--scenarios", type=_names, metavar="A,B",
                        help="comma-separated, from room, city, urban, office, hard (default room, or "
                        "only the --scenario-file ones where given)")
    parser.add_argument("--scenario-file", type=Path, action="append", default=[], metavar="F",
                        help="also a scenario of your own, as TOML (like sim_twin/scenario_files/*.toml); "
                        "repeatable")
    parser.add_argument("--episodes", type=int, default=20,
                        help="episodes per policy and scenario (default 20: the intervals want that many)")
    parser.add_argument("--seed", type=int, default=0, help="picks the episodes; every policy gets the same")
    parser.add_argument("--frames", "--max-steps", dest="frames", type=int, default=SESSION_STEPS,
                        metavar="N", help=f"episode length in camera frames, one action each (default "
                        f"{SESSION_STEPS}: the whole 60 s session); AD-VAT's {MAX_STEPS}-step score comes "
                        f"from the first {MAX_STEPS} of the same runs (--max-steps is the old name)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="parallel episodes")
    parser.add_argument("--checkpoint", type=_checkpoint, action="append", default=[], metavar="VARIANT=PATH",
                        help="score this checkpoint as VARIANT instead of the shipped one")
    parser.add_argument("--out", type=Path, help="report folder (default runs/eval-TIME); its episodes/ "
                        "keeps every finished episode")
    parser.add_argument("--resume", action="store_true",
                        help="go on with the episodes --out already holds: run only the missing ones "
                        "(a long evaluation in several sittings)")
    parser.add_argument("--recording", type=Path, metavar="FILE",
                        help="score a recorded twin session (MCAP with the twin's ground truth) instead")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    parser.add_argument("--no-progress", action="store_true")


def _score_recording(args: argparse.Namespace) -> int:
    from ease_agent.evaluation.session import recording_summary
    from ease_cli.commands.sim import _format
    from firmware_bridge.record.mcap_file import RecordingError, check_readable

    try:
        check_readable(args.recording)
        summary = recording_summary(args.recording)
    except (RecordingError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    print(json.dumps(summary) if args.json else _format(summary), flush=True)
    return 0


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    if args.recording is not None:
        return _score_recording(args)
    from ease_agent.evaluation import report
    from ease_agent.evaluation.policies import LEARNED
    from ease_agent.evaluation.results import episode_record, figures, group, summary
    from ease_agent.evaluation.runner import EvalConfig, jobs, run_all
    from ease_agent.evaluation.store import EpisodeStore
    from firmware_bridge.version import code_version

    checkpoints = dict(args.checkpoint)
    for name, path in checkpoints.items():
        if name not in LEARNED:
            raise UsageError(f"--checkpoint {name}=...: checkpoints are for {', '.join(LEARNED)}")
        if not path.is_file():
            raise UsageError(f"checkpoint {path} for {name} does not exist")
    files = [scenario_file(path) for path in args.scenario_file]
    named = args.scenarios or (() if files else ("room",))
    try:
        config = EvalConfig(policies=args.policies, episodes=args.episodes,
                            scenarios=(*named, *(f.name for f in files if f.name not in named)),
                            seed=args.seed, frames=args.frames, workers=args.workers,
                            checkpoints=checkpoints, extra_scenarios=tuple(files))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    out = args.out or Path("runs") / time.strftime("eval-%Y%m%d-%H%M%S")
    store = EpisodeStore(out / "episodes")
    todo = jobs(config)
    wanted = [job.key for job in todo]
    models = {job.policy: job.model for job in todo}
    held = frozenset(job.key for job in todo if store.holds(job.key, job.model))
    if held and not args.resume:
        raise UsageError(f"{out} already holds {len(held)} of these {len(wanted)} episodes; add --resume "
                         "to run only the others, or choose another --out")
    replaced = sum(job.key in store and job.key not in held for job in todo)
    if replaced:
        print(f"ease eval: {replaced} episode(s) in {store.folder} were run with another checkpoint "
              "(or focus measurement) than the one named now; they run again", file=sys.stderr)
    if store.damaged_lines:
        print(f"ease eval: {store.damaged_lines} damaged line(s) in {store.folder} skipped; "
              "their episodes run again", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    command = shlex.join(["ease", "eval", *sys.argv[2:]]) if sys.argv[1:2] == ["eval"] else "ease eval"
    horizons, version, first_seed = config.horizons(), code_version(), config.seeds()[0]
    started = time.monotonic()
    with tqdm(total=len(wanted), initial=len(held), unit="episode", disable=args.no_progress,
              dynamic_ncols=True) as bar:
        def done(trace) -> None:  # type: ignore[no-untyped-def]
            # Each scenario's first episode in detail: the plots draw it.
            detail = trace.seed == first_seed
            store.add(episode_record(trace, horizons, config.frames, version, detail=detail,
                                     model=models[trace.policy]))
            bar.set_postfix_str(f"{trace.policy}/{trace.scenario} AR {trace.score.reward:.0f}", refresh=False)
            bar.update()
        try:
            run_all(config, done, skip=held)
        except ValueError as exc:  # a policy that cannot run an episode (MIL without a first box)
            raise UsageError(f"an episode could not run: {exc}") from None
        except KeyboardInterrupt:
            bar.close()
            on_disk = EpisodeStore(store.folder)  # read back: the interrupt may have come mid-add
            kept = sum(key in on_disk for key in wanted)
            print(f"ease eval: interrupted; {kept} of {len(wanted)} episodes kept in {store.folder} "
                  "(the running ones are lost); the same command with --resume goes on", file=sys.stderr)
            raise
    records = store.records(wanted)
    details = {p: {s: figures(rs, horizons) for s, rs in by.items()} for p, by in group(records).items()}
    headline = summary(details)
    seconds = time.monotonic() - started
    provenance = {"code_versions": store.code_versions(wanted), "resumed_episodes": len(held),
                  "episode_seconds": round(sum(r.get("seconds") or 0.0 for r in records), 1)}
    results = report.write_results(out, config.as_dict() | provenance, headline, details, command, seconds)
    plots = report.plots(records, details, config.scenarios, out)
    written = report.write_report(out, command, config.as_dict() | provenance, details, plots, seconds)
    if args.json:
        print(json.dumps(headline))
    else:
        print(_format(headline))
        print(f"results: {results}\nreport:  {written}")
    return 0


def _interval(estimate: dict[str, Any], digits: int) -> str:
    if estimate["ci95"] is None:
        return f"{estimate['mean']:.{digits}f}"
    low, high = estimate["ci95"]
    return f"{estimate['mean']:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def _format(headline: dict[str, Any]) -> str:
    """Two lines per policy and scenario, the session and AD-VAT's horizon, each figure with its
    95 % interval (t for means, Wilson for the kept share)."""
    lines = []
    for policy, by in headline["policies"].items():
        for scenario, row in by.items():
            for k, name in enumerate(("session", "advat")):
                fig = row[name]
                kept = fig["kept"]
                label = f"{policy:>12} {scenario:<7}" if k == 0 else " " * 20
                extra = (f"  IoU {row['iou']:.2f} (fixed interval {row['iou_fixed_interval']:.2f})"
                         if k == 0 and "iou" in row else "")
                lines.append(f"{label} {name:<7} {fig['steps']:>5}: AR {_interval(fig['AR'], 0):<18} "
                             f"AL {_interval(fig['AL'], 0):<18} kept {kept['share']:.2f} "
                             f"[{kept['ci95'][0]:.2f}, {kept['ci95'][1]:.2f}]  "
                             f"in view {_interval(fig['in_view'], 2)}{extra}")
    return "\n".join(lines)
