"""`ease bench`: run every benchmark in `benchmarks/`, each against its baseline in the same run;
write the results and the summary table in docs/benchmarks.md."""

from __future__ import annotations

import argparse
import json
import sys

from ease_cli.options import BusOptions, UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ease_cli.bench_suite import SUITE

    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: short, and no results or summary written")
    names = ", ".join(b.name + (" (only when named)" if b.on_request else "") for b in SUITE)
    parser.add_argument("--only", metavar="A,B", help=f"comma-separated, from {names}")
    parser.add_argument("--json", action="store_true",
                        help='print {NAME: {"value", "baseline", "ratio", "unit", "target", "met"}} '
                             "at the end")


def run(args: argparse.Namespace, bus: BusOptions) -> int:
    from ease_cli.bench_suite import Outcome, SuiteError, run_all, select, summary_table, write_summary

    if bus.profile == "robot":
        raise UsageError("ease bench runs every benchmark on a private local bus of its own (a fresh "
                         "rendezvous port), never on a robot's: use the local profile")
    names = tuple(n.strip() for n in args.only.split(",") if n.strip()) if args.only else None
    try:
        chosen = select(names)
    except SuiteError as exc:
        raise UsageError(str(exc)) from None

    def report(index: int, outcome: Outcome) -> None:
        state = f"failed ({outcome.error})" if outcome.error else \
            ", ".join(f"{n} {f['ratio']:.3g}x" for n, f in outcome.figures.items())
        print(f"[{index + 1}/{len(chosen)}] {outcome.benchmark.name} ({outcome.seconds:.0f} s): {state}",
              file=sys.stderr, flush=True)

    print(f"ease bench: {len(chosen)} benchmark(s){' (quick)' if args.quick else ''}", file=sys.stderr)
    outcomes = run_all(chosen, args.quick, report)
    if not args.quick:
        write_summary(outcomes)
        print("ease bench: results in benchmarks/results/, summary in docs/benchmarks.md", file=sys.stderr)
    if args.json:
        print(json.dumps({name: figure for o in outcomes for name, figure in o.figures.items()}))
    else:
        print(summary_table(outcomes))
    return 1 if any(o.error for o in outcomes) else 0
