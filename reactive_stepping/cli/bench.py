"""``reactive-stepping bench``: p50/p99/max of every hot path, baselines in the same run."""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from typing import Any

from reactive_stepping.bench import BENCHMARKS, COLLECTOR


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``bench``."""
    parser.add_argument("--n", type=int, default=10_000, help="timed iterations per benchmark")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--only", nargs="*", default=None, help="run only these benchmark modules (short names)"
    )
    parser.add_argument(
        "--gc",
        choices=("between-ticks", "automatic"),
        default="between-ticks",
        help="between-ticks: Python's garbage collection after each timed tick, as the nodes "
        "run it (default); automatic: wherever CPython's thresholds fall, inside ticks",
    )


def run(args: argparse.Namespace) -> int:
    """Run the benchmarks and print their percentiles."""
    results: dict[str, Any] = {}
    if args.gc == "between-ticks":
        COLLECTOR.start()
    try:
        _run_modules(args, results)
    finally:
        COLLECTOR.stop()
    results["gc"] = args.gc
    if args.json:
        print(json.dumps(results))
        return 0
    for key, stats in results.items():
        if isinstance(stats, dict) and "p50" in stats:
            print(
                f"{key:28s} p50 {stats['p50']:9.1f} us   p99 {stats['p99']:9.1f} us"
                f"   max {stats['max']:9.1f} us   (n={stats.get('n', '?')})"
            )
        else:
            print(f"{key:28s} {stats}")
    sys.stdout.flush()
    return 0


def _run_modules(args: argparse.Namespace, results: dict[str, Any]) -> None:
    for module_name in BENCHMARKS:
        short = module_name.rsplit(".", 1)[1]
        if args.only is not None and short not in args.only:
            continue
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue  # benchmark not built yet
            raise
        results.update(module.run(args.n))
