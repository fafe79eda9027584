"""``vgt reproduce``: the paper's ten targets, Table 2 side by side, Figures 6-8."""

from __future__ import annotations

import argparse
import sys

from .common import EXIT_OK

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """Register ``reproduce`` on the sub-parsers ``sub``."""
    p = sub.add_parser("reproduce", help="reproduce the paper's example: Table 2, Figures 6-8")
    p.add_argument(
        "--out", default="reproduce_out", metavar="DIR", help="output folder for figures"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the paper's ten targets, print Table 2 side by side, write the figures."""
    from pathlib import Path

    from ..reproduce import format_report, reproduce_paper

    Path(args.out).mkdir(parents=True, exist_ok=True)  # fail on a bad folder before the work
    rep = reproduce_paper()
    print(format_report(rep))
    try:
        from ..viz.paper_figures import write_paper_figures

        paths = write_paper_figures(rep, args.out)
    except ImportError as err:
        print(f"vgt: figures skipped: {err} (pip install 'vgt[plot]')", file=sys.stderr)
        return EXIT_OK
    print("\nfigures written:")
    for p in paths:
        print(f"  {p}")
    return EXIT_OK
