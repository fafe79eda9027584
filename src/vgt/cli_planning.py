"""Planning commands of the CLI: ``plan``, ``reproduce`` (and ``move`` when available)."""

from __future__ import annotations

import json
import math
import sys

EXIT_OK, EXIT_GOAL_NOT_MET, EXIT_BAD_INPUT = 0, 1, 2


def add_commands(sub, common) -> None:
    """Register the planning sub-commands on ``sub``."""
    p = sub.add_parser("plan", help="plan a final configuration whose tip reaches a target")
    p.add_argument("--target", type=float, nargs=3, metavar=("X", "Y", "Z"))
    p.add_argument("--targets", metavar="FILE.csv", help="batch: one target x,y,z per line")
    p.add_argument("--method", default="default", help="paper | default (default: default)")
    p.add_argument("--html", metavar="FILE", help="write a 3D viewer of the plan")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="processes for --targets (default: cores)",
    )
    common(p)
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("reproduce", help="reproduce the paper's example: Table 2, Figures 6-8")
    p.add_argument(
        "--out", default="reproduce_out", metavar="DIR", help="output folder for figures"
    )
    p.set_defaults(func=cmd_reproduce)

    try:
        from . import cli_motion
    except ImportError:  # motion lands with its own issue
        return
    cli_motion.add_commands(sub, common)


def _bad(message: str):
    from .cli import _UsageError

    return _UsageError(message)


def _check_target(values) -> list[float]:
    for v in values:
        if not math.isfinite(v):
            raise _bad(f"--target: every value must be finite, got {v}")
    return list(values)


def cmd_plan(args) -> int:
    """Plan for one target (or a CSV of targets) and print the result."""
    from .api import plan
    from .cli import _scene
    from .planning.api import METHODS

    if args.method not in METHODS:
        raise _bad(f"--method: unknown method {args.method!r} (expected {' or '.join(METHODS)})")
    if args.workers is not None and args.workers < 1:
        raise _bad(f"--workers: expected an integer >= 1, got {args.workers}")
    if (args.target is None) == (args.targets is None):
        raise _bad("plan: give exactly one of --target X Y Z or --targets FILE.csv")
    scene = _scene(args)
    if args.targets is not None:
        from .cli_batch import plan_targets_file

        return plan_targets_file(scene, args)
    result = plan(scene, _check_target(args.target), method=args.method)
    if args.html:
        from .viz.viewer import write_viewer_html

        write_viewer_html(args.html, scene, result.actuators, target=result.target)
    if args.json:
        print(json.dumps(result.to_json_dict()))
    else:
        print(_describe(result))
    return EXIT_OK if result.success else EXIT_GOAL_NOT_MET


def _describe(result) -> str:
    lines = [
        f"status     : {result.status} ({'success' if result.success else 'goal not met'})",
        f"message    : {result.message}",
        f"target     : {_vec(result.target)}",
        f"tip        : {_vec(result.tip)}",
        f"objective  : {result.objective:.10g}",
        f"iterations : {result.iterations}, solve time {1e3 * result.solve_time:.3f} ms, "
        f"max violation {result.max_violation:.3g}",
        "nodes      :",
        *(f"  O{i + 1} = {_vec(p)}" for i, p in enumerate(result.nodes)),
    ]
    if result.actuators is not None:
        lines.append("actuators  :")
        lines += [f"  module {i + 1}: {_vec(a)}" for i, a in enumerate(result.actuators)]
    return "\n".join(lines)


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:.4f}" for x in v) + ")"


def cmd_reproduce(args) -> int:
    """Run the paper's ten targets, print Table 2 side by side, write the figures."""
    from pathlib import Path

    from .reproduce import format_report, reproduce_paper

    Path(args.out).mkdir(parents=True, exist_ok=True)  # fail on a bad folder before the work
    rep = reproduce_paper()
    print(format_report(rep))
    try:
        from .viz.paper_figures import write_paper_figures

        paths = write_paper_figures(rep, args.out)
    except ImportError as err:
        print(f"vgt: figures skipped: {err} (pip install 'vgt[plot]')", file=sys.stderr)
        return EXIT_OK
    print("\nfigures written:")
    for p in paths:
        print(f"  {p}")
    return EXIT_OK
