"""``vgt workspace``: plan every target of a grid or of uniform samples in a box, on Dask.

Writes ``DIR/points.parquet`` (one row per target), ``DIR/summary.json``,
``DIR/slice_{x,y,z}.png``, ``DIR/reachable.json`` and the run's
``manifest.json`` and ``parts/`` (see :mod:`vgt.maps`). Exit 0 when the
map is complete, whatever it reached; 2 for bad input.
"""

from __future__ import annotations

import argparse

from .common import EXIT_OK, add_map_options, emit, load_scene_arg, map_arguments

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """Register ``workspace`` on the sub-parsers ``sub``."""
    p = sub.add_parser("workspace", help="map what the arm reaches in a box (on Dask)")
    add_map_options(p)
    p.add_argument(
        "--config", metavar="FILE", help="scene file (TOML); default: the paper's example"
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=run)


def _text(summary: dict) -> str:
    v = summary["volume"]
    how = (
        f"{100 * v['confidence']:g} % binomial interval"
        if v["method"] == "binomial"
        else "grid boundary bound"
    )
    counts = ", ".join(f"{k} {n}" for k, n in summary["counts"].items())
    cl = summary["cluster"]
    lines = [
        f"targets  : {summary['n_targets']} ({summary['resumed']} taken from the earlier run)",
        f"reached  : {summary['n_reached']} (success {summary['n_success']}; {counts})",
        f"volume   : {v['value']:.6g} in [{v['low']:.6g}, {v['high']:.6g}] ({how}); "
        f"{100 * v['fraction']:.3g} % of the box",
        f"cluster  : {cl.get('kind', 'none')} {cl.get('scheduler', '')} "
        f"({cl.get('workers', 0)} workers)",
    ]
    if "reuse" in summary:
        r = summary["reuse"]
        starts = ", ".join(f"{k} {n}" for k, n in r["starts"].items())
        lines.append(
            f"reuse    : forward map {r['n_cells']} cells from {r['n_samples']} samples "
            f"({r['seconds']:.2f} s); rows by start: {starts}"
        )
    lines += [f"wrote    : {p}" for p in summary["files"].values()]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Map the workspace and print its summary."""
    from ..mapping import workspace

    kwargs = map_arguments(args)
    res = workspace(load_scene_arg(args), **kwargs)
    summary = res.summary()
    emit(summary, args.json, _text(summary))
    return EXIT_OK
