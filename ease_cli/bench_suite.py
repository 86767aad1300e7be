"""The benchmark suite behind `ease bench`: which scripts in `benchmarks/` run, how each is run
(full and quick), how its headline figures are read back, and the summary table in
docs/benchmarks.md.

Each script runs in its own interpreter (they start Zenoh sessions, twins and agents, and pin
cores), writes its full record to `benchmarks/results/<name>.json` unless quick, and hands the
same record to the suite through a copy file (`common.COPY_ENV`), so a quick run overwrites
nothing that is committed.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"
SUMMARY = ROOT / "docs" / "benchmarks.md"
COPY_ENV = "EASE_BENCH_RECORD"  # benchmarks/common.py reads the same name
FIGURE_KEYS = ("value", "baseline", "ratio", "unit", "target", "met")
RESULTS_HINT = "The full records, with details and each command, are in `benchmarks/results/<name>.json`"


@dataclass(frozen=True)
class Benchmark:
    name: str
    script: str
    about: str
    arguments: tuple[str, ...] = ()  # for a full run (a quick one adds --quick instead)
    timeout_s: float = 900.0
    #: Run only when named (`--only`): too long for every run; its recorded figures still show.
    on_request: bool = False


SUITE: tuple[Benchmark, ...] = (
    Benchmark("protocols", "bench_protocols.py",
              "Kobuki and Dynamixel parsers against their link's byte rate"),
    Benchmark("drivers", "bench_drivers.py", "base watchdog stop latency and arm joint-state rate"),
    Benchmark("bus", "bench_bus.py", "a camera frame through the project's bus against plain Zenoh"),
    Benchmark("twin", "bench_twin.py", "twin render and step rate against 30 fps"),
    Benchmark("perception", "bench_perception.py", "the perception step against the bare encoder"),
    Benchmark("training", "bench_training.py", "training frames/s with learning, environments in processes"),
    Benchmark("agent", "bench_agent.py", "the agent at frame rate with the twin rendering"),
    Benchmark("recorder", "bench_recorder.py", "recorder throughput against the live data rate",
              arguments=("--seconds", "120")),
    Benchmark("scaling", "bench_scaling.py", "perception at 160/224/320 px, the twin with 1/2/4 people"),
    Benchmark("soak", "soak.py", "10 minutes of twin, drivers, agent and recorder: memory, rates, loss",
              timeout_s=1200.0, on_request=True),
)


class SuiteError(RuntimeError):
    """A suite that cannot run (no benchmarks folder, an unknown name)."""


@dataclass
class Outcome:
    benchmark: Benchmark
    seconds: float
    figures: dict[str, dict[str, Any]] = field(default_factory=dict)
    record: dict[str, Any] = field(default_factory=dict)
    error: str = ""


def select(names: tuple[str, ...] | None) -> tuple[Benchmark, ...]:
    if not BENCHMARKS.is_dir():
        raise SuiteError(f"no benchmarks folder at {BENCHMARKS}: `ease bench` runs from a checkout of "
                         "the repository")
    if not names:
        return tuple(b for b in SUITE if not b.on_request)
    known = {b.name: b for b in SUITE}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise SuiteError(f"unknown benchmark {', '.join(unknown)}; choose from {', '.join(known)}")
    return tuple(known[n] for n in names)


def figures(record: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The headline figures of a record: entries with every key of the suite's shape."""
    return {name: {key: entry[key] for key in FIGURE_KEYS} for name, entry in record.items()
            if isinstance(entry, dict) and all(key in entry for key in FIGURE_KEYS)}


def run(benchmark: Benchmark, quick: bool) -> Outcome:
    with tempfile.TemporaryDirectory(prefix="ease-bench-") as folder:
        copy = Path(folder) / "record.json"
        command = [sys.executable, str(BENCHMARKS / benchmark.script), *(("--quick",) if quick else
                                                                          benchmark.arguments)]
        started = time.monotonic()
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=benchmark.timeout_s,
                                  cwd=ROOT, env={**os.environ, COPY_ENV: str(copy)})
        except subprocess.TimeoutExpired:
            return Outcome(benchmark, time.monotonic() - started,
                           error=f"ran past its {benchmark.timeout_s:.0f} s limit")
        seconds = time.monotonic() - started
        if done.returncode != 0 or not copy.is_file():
            last = (done.stderr.strip().splitlines() or ["no output"])[-1]
            return Outcome(benchmark, seconds, error=f"exit status {done.returncode}: {last}")
        record = json.loads(copy.read_text())
    found = figures(record)
    if not found:
        return Outcome(benchmark, seconds, record=record,
                       error="its record has no figure in the suite's shape")
    return Outcome(benchmark, seconds, found, record)


def run_all(benchmarks: tuple[Benchmark, ...], quick: bool,
            on_done: Callable[[int, Outcome], None] | None = None) -> list[Outcome]:
    outcomes = []
    for index, benchmark in enumerate(benchmarks):
        outcome = run(benchmark, quick)
        outcomes.append(outcome)
        if on_done:
            on_done(index, outcome)
    return outcomes


def versions() -> dict[str, str]:
    found = {"python": platform.python_version()}
    for package in ("torch", "eclipse-zenoh", "pybullet", "mcap", "rerun-sdk"):
        try:
            found[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            found[package] = "not installed"
    return found


def _number(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "**no**"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def summary_table(outcomes: list[Outcome]) -> str:
    lines = ["| benchmark | figure | value | baseline | ratio | target | met | unit |",
             "|---|---|---|---|---|---|---|---|"]
    for outcome in outcomes:
        if outcome.error:
            lines.append(f"| {outcome.benchmark.name} | - | failed: {outcome.error} | | | | | |")
        for name, f in outcome.figures.items():
            cells = [outcome.benchmark.name, f"`{name}`", *(_number(f[key]) for key in FIGURE_KEYS[:3]),
                     _number(f["target"]), _number(f["met"]), f["unit"]]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def recorded(benchmark: Benchmark) -> Outcome | None:
    """A benchmark's figures from its committed results file (for one the run left out)."""
    path = BENCHMARKS / "results" / f"{benchmark.name}.json"
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    return Outcome(benchmark, 0.0, figures(record), record)


def with_recorded(outcomes: list[Outcome]) -> list[Outcome]:
    """Every benchmark of the suite, in its order: this run's outcome, or the recorded one."""
    ran = {o.benchmark.name: o for o in outcomes}
    merged = [ran.get(b.name) or recorded(b) for b in SUITE]
    return [o for o in merged if o is not None] + [o for o in outcomes if o.benchmark not in SUITE]


def write_summary(outcomes: list[Outcome], path: Path = SUMMARY) -> None:
    """docs/benchmarks.md: the machine, the versions, the date and every figure (those this run
    left out from their results files, with their dates)."""
    ran_now = {o.benchmark.name for o in outcomes}
    outcomes = with_recorded(outcomes)
    machine = f"{os.cpu_count()} CPUs, {platform.machine()}, {platform.system()}"
    version_text = ", ".join(f"{k} {v}" for k, v in versions().items())
    ran = ", ".join(f"{o.benchmark.name} {o.seconds:.0f} s" if o.benchmark.name in ran_now else
                    f"{o.benchmark.name} from its results file of {o.record.get('date', 'unknown date')}"
                    for o in outcomes)
    text = f"""# Benchmarks

Written by `ease bench` on {time.strftime("%Y-%m-%d %H:%M")} ({machine}; {version_text}).
Each figure is compared with a baseline measured in the same run (or a fixed rate where the
baseline is the camera's or a target's, as its unit says); ratio = value / baseline; the target
is for the ratio (at most for costs, at least for rates; "-" where the figure is informational).
{RESULTS_HINT}; what
each benchmark does and the history of the figures are in `benchmarks/README.md`.

{summary_table(outcomes)}

Time per benchmark in this run: {ran}.
"""
    path.write_text(text)
