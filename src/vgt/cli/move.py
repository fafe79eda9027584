"""``vgt move``: plan the goal, then a timed, certified motion to it.

The ``status`` printed is the planner's (:data:`vgt.planning.STATUS_MESSAGES`)
when the goal was planned and the motion made, else the motion's failure
status (:data:`vgt.motion.MOTION_STATUS_MESSAGES`); ``motion_status`` is
always the motion's.
"""

from __future__ import annotations

import argparse

from .common import (
    UsageError,
    add_scene_options,
    exit_code,
    finite_float,
    load_scene_arg,
    positive_float,
    print_json,
)

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """Register ``move`` on the sub-parsers ``sub``."""
    p = sub.add_parser("move", help="plan a goal and a timed motion to it")
    p.add_argument("--target", type=finite_float, nargs=3, metavar=("X", "Y", "Z"), required=True)
    p.add_argument(
        "--rate", type=positive_float, default=50.0, metavar="HZ", help="sampling rate (Hz)"
    )
    p.add_argument(
        "--timing",
        choices=("smooth", "stops"),
        default="smooth",
        help="smooth: a C2 path timed with TOPP-RA and bounded jerk, no stop (default); "
        "stops: Ruckig per edge, at rest at every waypoint",
    )
    p.add_argument("--out", metavar="FILE", help="write the samples (.csv or .json)")
    p.add_argument("--html", metavar="FILE", help="write a 3D viewer playing the motion")
    p.add_argument(
        "--plots", metavar="DIR", help="write PNGs: the goal configuration and the motion over time"
    )
    add_scene_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plan with the default planner, then the motion; write CSV/JSON, the viewer, the plots."""
    from ..motion import move

    if args.out and not args.out.endswith((".csv", ".json")):
        raise UsageError(f"--out: expected a .csv or .json file, got {args.out}")
    scene = load_scene_arg(args)
    result = move(scene, args.target, rate_hz=args.rate, timing=args.timing, progress=not args.json)
    motion = result.motion
    if motion.success:
        if args.out:
            motion.write(args.out)
        if args.html:
            from ..viz.viewer import write_viewer_html

            write_viewer_html(args.html, scene, motion, target=result.plan.target)
        if args.plots:
            _write_plots(args.plots, scene, motion, result.plan.target)
    out = result.to_json_dict()
    _report(args, out)
    return exit_code(out["success"])


def _write_plots(folder: str, scene, motion, target) -> None:
    from pathlib import Path

    from ..viz.plots import plot_motion_summary, pyplot, save_figure, save_snapshot

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    save_snapshot(out / "goal.png", scene, motion.goal, target=target, tip_path=motion.tip)
    pyplot()
    save_figure(plot_motion_summary(motion)[0].figure, out / "motion.png", dpi=110)


def _report(args: argparse.Namespace, out: dict) -> None:
    if args.json:
        print_json(out)
        return
    for key in (
        "status",
        "message",
        "duration_s",
        "time_optimal_bound_s",
        "samples",
        "min_clearance_along_motion",
        "min_self_clearance_along_motion",
        "certified",
    ):
        if key in out:
            print(f"{key:28s}: {out[key]}")
