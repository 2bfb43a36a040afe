"""``reactive-stepping report FILE.mcap [--out DIR] [--compare OTHER.mcap]``."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``report``."""
    parser.add_argument("mcap", type=Path, help="recorded run (run.mcap)")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: report/ beside FILE)"
    )
    parser.add_argument("--compare", type=Path, default=None,
                        help="second recording overlaid on the plots (e.g. reactive off)")


def run(args: argparse.Namespace) -> int:
    """Write the figures and summary; print their paths."""
    import sys

    from reactive_stepping.recording.mcap_io import cut_notice, is_cut
    from reactive_stepping.recording.report import write_report

    for path in (args.mcap, args.compare):
        if path is not None and Path(path).is_file() and is_cut(path):
            print(f"reactive-stepping report: {cut_notice(path)}", file=sys.stderr)
    out = args.out if args.out is not None else args.mcap.parent / "report"
    written = write_report(args.mcap, out, compare=args.compare)
    for f in written["figures"]:
        print(f)
    if "loop_stages" in written:
        print(written["loop_stages"])
    print(written["summary"])
    return 0
