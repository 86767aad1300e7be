"""`ease bench`: runs the benchmark scripts, reads each one's headline figures back in the
suite's shape, and writes nothing on a quick run; a failing benchmark is reported, not hidden."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ease_cli.bench_suite import (
    FIGURE_KEYS,
    RESULTS_HINT,
    SUITE,
    Benchmark,
    Outcome,
    figures,
    run,
    summary_table,
    write_summary,
)

ROOT = Path(__file__).resolve().parents[2]


def ease_bench(*arguments: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ease_cli.main", "bench", *arguments], capture_output=True,
                          text=True, timeout=600, cwd=ROOT)


@pytest.mark.timeout(300)  # the training benchmark spawns its environment processes twice
def test_a_quick_run_prints_every_figure_in_the_suites_shape_and_writes_nothing() -> None:
    committed = ROOT / "benchmarks" / "results" / "protocols.json"
    before = committed.read_bytes()
    done = ease_bench("--quick", "--only", "protocols,training", "--json")
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout.strip().splitlines()[-1])
    assert {"kobuki_parser", "dynamixel_parser", "training", "training_vs_environment"} <= set(printed)
    for name, figure in printed.items():
        assert set(figure) == set(FIGURE_KEYS), name
        assert figure["value"] > 0 and figure["baseline"] > 0
        assert abs(figure["ratio"] - figure["value"] / figure["baseline"]) < 1e-6 * figure["ratio"]
    kobuki, informational = printed["kobuki_parser"], printed["training_vs_environment"]
    assert kobuki["met"] is (kobuki["ratio"] >= kobuki["target"])
    assert informational["target"] is None and informational["met"] is None
    assert "[1/2] protocols" in done.stderr and "[2/2] training" in done.stderr
    assert committed.read_bytes() == before  # a smoke run leaves the committed results alone


def test_unknown_benchmarks_are_explained() -> None:
    done = ease_bench("--quick", "--only", "warp")
    assert done.returncode == 2 and "unknown benchmark warp" in done.stderr
    assert all(b.name in done.stderr for b in SUITE)


def test_a_plain_run_leaves_out_what_runs_only_on_request() -> None:
    from ease_cli.bench_suite import select

    on_request = {b.name for b in SUITE if b.on_request}
    assert on_request == {"soak"}  # ten minutes: only when named
    assert not on_request & {b.name for b in select(None)}
    assert [b.name for b in select(("soak",))] == ["soak"]


def test_figures_are_read_from_a_record_and_failures_reach_the_summary(tmp_path: Path) -> None:
    headline = {"value": 2.0, "baseline": 1.0, "ratio": 2.0, "unit": "x", "target": 1.5, "met": True}
    record = {"a": {**headline, "p99": 3}, "details": {"value": 1.0}, "machine": {"cpus": 2}}
    assert figures(record) == {"a": headline}  # the details stay in the record
    good = Outcome(Benchmark("good", "bench_good.py", "about"), 1.0, figures(record), record)
    bad = Outcome(Benchmark("bad", "bench_bad.py", "about"), 2.0, error="exit status 1: boom")
    table = summary_table([good, bad])
    assert "| good | `a` | 2 | 1 | 2 | 1.5 | yes | x |" in table and "failed: exit status 1: boom" in table
    out = tmp_path / "benchmarks.md"
    write_summary([good, bad], out)
    text = out.read_text()
    assert text.startswith("# Benchmarks") and "torch" in text and "good 1 s, bad 2 s" in text
    # The suite's benchmarks this run left out come from their committed results files.
    assert "| protocols | `kobuki_parser` |" in text and "protocols from its results file of" in text
    assert RESULTS_HINT in text


def test_a_benchmark_that_fails_is_reported_with_its_error() -> None:
    outcome = run(Benchmark("missing", "bench_missing.py", "not there"), quick=True)
    assert outcome.error.startswith("exit status 2") and "bench_missing.py" in outcome.error
    assert outcome.figures == {}


def test_the_agent_profile_folds_py_spy_samples_of_a_live_agent() -> None:
    """benchmarks/profile_agent.py against a real `ease sim`: py-spy samples the agent process and
    the fold finds the frame path in them (the encoder's ONNX Runtime call inside the step)."""
    done = subprocess.run([sys.executable, "benchmarks/profile_agent.py", "--quick"], capture_output=True,
                          text=True, timeout=400, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    record = json.loads(done.stdout[done.stdout.index("{"):])
    profile = record["profile"]
    assert profile["samples"] > 50
    share = profile["inclusive_share"]
    assert share["EaseAgent.step"] > 0.3 and 0 < share["Session.run"] <= share["Perception.step"]
    assert not set(share) & {"<module>", "Thread._bootstrap"}  # start-up frames are left out
    assert record["cpu_share_of_a_core"]["agent"] > 0.1 and "twin" in record["cpu_share_of_a_core"]


def test_the_soak_measures_growth_after_start_up_and_finds_missing_sequence_numbers(tmp_path: Path) -> None:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import soak

    from firmware_bridge.bus.messages import Header, VelocityCommand
    from firmware_bridge.bus.topics import Topic, spec
    from firmware_bridge.record.mcap_file import McapFile

    # A process that allocates 300 MB at start and then grows 0.5 MB a minute.
    samples = [(t, (300.0 if t > 20 else 10.0) + 0.5 * t / 60) for t in range(0, 600, 10)]
    assert abs(soak.growth_mb_per_min(samples) - 0.5) < 1e-6
    assert abs(soak.growth_mb_per_min([(t, 100.0) for t in range(0, 600, 10)])) < 1e-9
    # A recording with sequence numbers 3 and 7 of ten missing.
    command = spec(Topic.BASE_CMD_VEL)
    out = McapFile(tmp_path / "soak.mcap", {"test": "soak"})
    for seq in (s for s in range(10) if s not in (3, 7)):
        message = VelocityCommand(header=Header(stamp_ns=seq + 1, seq=seq), linear_x=0.1, angular_z=0.0)
        out.write(command, command.key("locobot"), command.encode(message), seq + 1, seq + 1, seq)
    out.finish()
    assert soak.recorder_loss(tmp_path / "soak.mcap") == ({"base/cmd_vel": 2}, 8)
