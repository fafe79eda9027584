"""``vgt sweep``: the workspace map of every design of a parameter grid, on one Dask cluster.

``--param NAME=V1,V2,...`` (repeatable) for ``batten``, ``longeron``,
``joint_offset``, ``modules`` and ``stroke`` (values ``MIN:MAX``). Writes
``DIR/sweep.parquet``, ``DIR/sweep.csv``, ``DIR/sweep_{volume,clearance,
stroke_margin}.png`` and one map folder per design (``DIR/design-<i>/``).
"""

from __future__ import annotations

import argparse

from .common import EXIT_OK, UsageError, add_map_options, emit, load_scene_arg, map_arguments

__all__ = ["add_parser", "parse_param", "run"]


def parse_param(text: str) -> tuple[str, list]:
    """``NAME=V1,V2`` -> ``(NAME, [V1, V2])``; ``stroke`` values are ``MIN:MAX`` pairs."""
    import math

    name, sep, values = text.partition("=")
    if not sep or not values:
        raise UsageError(f"--param: expected NAME=V1,V2,..., got {text!r}")
    out: list = []
    for item in values.split(","):
        try:
            if name == "modules":
                out.append(int(item))
            elif name == "stroke":
                lo, hi = item.split(":")
                out.append((float(lo), float(hi)))
            else:
                out.append(float(item))
        except ValueError as err:
            want = {"modules": "an integer", "stroke": "MIN:MAX"}.get(name, "a number")
            raise UsageError(f"--param {name}: expected {want}, got {item!r}") from err
        flat = out[-1] if isinstance(out[-1], tuple) else (out[-1],)
        if not all(math.isfinite(v) for v in flat):
            raise UsageError(f"--param {name}: every value must be finite, got {item!r}")
    return name.strip(), out


def add_parser(sub) -> None:
    """Register ``sweep`` on the sub-parsers ``sub``."""
    p = sub.add_parser("sweep", help="workspace maps over a grid of module designs (on Dask)")
    p.add_argument(
        "--param",
        action="append",
        required=True,
        metavar="NAME=V1,V2,...",
        help="a swept parameter: batten, longeron, joint_offset, modules, stroke (MIN:MAX)",
    )
    add_map_options(p)
    p.add_argument(
        "--config", metavar="FILE", help="scene file (TOML); default: the paper's example"
    )
    p.add_argument("--json", action="store_true", help="print the table as one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Sweep the designs and print one line per design."""
    from ..mapping import sweep

    params = dict(parse_param(t) for t in args.param)
    kwargs = map_arguments(args)
    out = kwargs.pop("out")
    res = sweep(load_scene_arg(args), params, out=out, **kwargs)
    names = list(res.rows[0])
    text = "\n".join(
        [",".join(names)]
        + [
            ",".join(f"{r[k]:.6g}" if isinstance(r[k], float) else str(r[k]) for k in names)
            for r in res.rows
        ]
    )
    rows = [
        {k: (None if isinstance(v, float) and v != v else v) for k, v in r.items()}
        for r in res.rows
    ]  # JSON has no NaN: a design that reaches nothing has no margins
    emit({"rows": rows, "files": {k: str(v) for k, v in res.files.items()}}, args.json, text)
    return EXIT_OK
