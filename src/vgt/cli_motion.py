"""The ``vgt move`` command: plan the goal, then a timed, certified motion to it."""

from __future__ import annotations

import json
import math

EXIT_OK, EXIT_GOAL_NOT_MET = 0, 1


def add_commands(sub, common) -> None:
    """Register ``move`` on ``sub``."""
    p = sub.add_parser("move", help="plan a goal and a timed motion to it")
    p.add_argument("--target", type=float, nargs=3, metavar=("X", "Y", "Z"), required=True)
    p.add_argument("--rate", type=float, default=50.0, metavar="HZ", help="sampling rate (Hz)")
    p.add_argument("--out", metavar="FILE", help="write the samples (.csv or .json)")
    p.add_argument("--html", metavar="FILE", help="write a 3D viewer playing the motion")
    p.add_argument(
        "--plots", metavar="DIR", help="write PNGs: the goal configuration and the motion over time"
    )
    common(p)
    p.set_defaults(func=cmd_move)


def cmd_move(args) -> int:
    """Plan with the default planner, then the motion; write CSV/JSON and the viewer."""
    from .cli import _scene, _UsageError
    from .errors import PlanningError
    from .motion import move

    for v in args.target:
        if not math.isfinite(v):
            raise _UsageError(f"--target: every value must be finite, got {v}")
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise _UsageError(f"--rate: must be a positive number, got {args.rate}")
    if args.out and not args.out.endswith((".csv", ".json")):
        raise _UsageError(f"--out: expected a .csv or .json file, got {args.out}")
    scene = _scene(args)
    try:
        result, motion = move(scene, args.target, rate_hz=args.rate, progress=not args.json)
    except PlanningError as err:
        _report(args, {"status": "no_motion", "success": False, "message": str(err)})
        return EXIT_GOAL_NOT_MET
    if motion is None:
        _report(args, {**result.to_json_dict(), "motion": None})
        return EXIT_GOAL_NOT_MET
    if args.out:
        motion.write(args.out)
    if args.html:
        from .viz.viewer import write_viewer_html

        write_viewer_html(args.html, scene, motion, target=result.target)
    if args.plots:
        _write_plots(args.plots, scene, motion, result.target)
    summary = {
        **result.to_json_dict(),
        "duration_s": motion.duration,
        "time_optimal_bound_s": motion.time_optimal_bound,
        "samples": len(motion.t),
        "min_clearance_along_motion": float(motion.clearance.min()),
        "certified": motion.certified,
    }
    _report(args, summary)
    return EXIT_OK if result.success and motion.certified else EXIT_GOAL_NOT_MET


def _write_plots(folder: str, scene, motion, target) -> None:
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .viz.plots import plot_motion_summary, save_snapshot

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    save_snapshot(out / "goal.png", scene, motion.goal, target=target, tip_path=motion.tip)
    axes = plot_motion_summary(motion)
    axes[0].figure.savefig(out / "motion.png", dpi=110)
    plt.close(axes[0].figure)


def _report(args, summary: dict) -> None:
    if args.json:
        print(json.dumps(summary, default=float))
        return
    for key in (
        "status",
        "message",
        "duration_s",
        "time_optimal_bound_s",
        "samples",
        "min_clearance_along_motion",
        "certified",
    ):
        if key in summary:
            print(f"{key:28s}: {summary[key]}")
