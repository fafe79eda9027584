"""``vgt track``: the tip along a polyline read from a CSV file.

The file has a header ``x,y,z`` (optionally ``nx,ny,nz``, an end-plate normal
per vertex) and one vertex per row. The trajectory starts at ``[planner]
start``; exit code 0 when the whole path was followed within the tolerance,
1 when it was not (``status``, the arc length and the reason in the output,
the part that worked in ``--out``), 2 for bad input.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from .common import (
    UsageError,
    add_scene_options,
    exit_code,
    load_scene_arg,
    positive_float,
    print_json,
    read_rows,
)

__all__ = ["add_parser", "read_path", "run", "summary"]

_COLUMNS = (["x", "y", "z"], ["x", "y", "z", "nx", "ny", "nz"])


def add_parser(sub) -> None:
    """Register ``track`` on the sub-parsers ``sub``."""
    p = sub.add_parser("track", help="move the tip along a polyline (CSV: x,y,z[,nx,ny,nz])")
    p.add_argument("--path", metavar="FILE.csv", required=True, help="the polyline's vertices")
    p.add_argument(
        "--rate", type=positive_float, default=50.0, metavar="HZ", help="sampling rate (Hz)"
    )
    p.add_argument(
        "--tolerance",
        type=positive_float,
        default=0.1,
        metavar="D",
        help="largest distance of the tip from the path (length unit; default 0.1)",
    )
    p.add_argument(
        "--speed",
        type=positive_float,
        metavar="V",
        help="tip speed along the path (length unit per s); default as fast as the limits allow",
    )
    p.add_argument("--out", metavar="FILE", help="write the samples (.csv or .json)")
    p.add_argument("--html", metavar="FILE", help="write a 3D viewer playing the trajectory")
    add_scene_options(p)
    p.set_defaults(func=run)


def read_path(filename: str) -> np.ndarray:
    """The vertices of a path file, shape (k, 3) or (k, 6).

    Raises
    ------
    UsageError
        A header other than ``x,y,z`` or ``x,y,z,nx,ny,nz``, a row of the
        wrong length, or a value that is not a finite number (named by row).
    """
    rows = read_rows(filename, "--path")
    if not rows:
        raise UsageError(f"--path: {filename} is empty")
    header = [c.strip().lower() for c in rows[0]]
    if header not in _COLUMNS:
        raise UsageError(
            f"--path: expected a header x,y,z or x,y,z,nx,ny,nz, got {','.join(header)}"
        )
    out = []
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise UsageError(f"--path: row {line} has {len(row)} values, expected {len(header)}")
        try:
            values = [float(c) for c in row]
        except ValueError:
            raise UsageError(f"--path: row {line} is not numbers: {','.join(row)}") from None
        if not all(math.isfinite(v) for v in values):
            raise UsageError(f"--path: row {line} has a value that is not finite")
        out.append(values)
    if len(out) < 2:
        raise UsageError(f"--path: expected at least 2 vertices, got {len(out)}")
    return np.array(out)


def run(args: argparse.Namespace) -> int:
    """Track the path; write CSV/JSON and the viewer; print the summary."""
    from ..motion.tracking import track

    if args.out and not args.out.endswith((".csv", ".json")):
        raise UsageError(f"--out: expected a .csv or .json file, got {args.out}")
    path = read_path(args.path)
    scene = load_scene_arg(args)
    traj = track(scene, path, tolerance=args.tolerance, speed=args.speed, rate_hz=args.rate)
    if args.out:
        traj.write(args.out)
    if args.html and traj.t.size:
        from ..viz.viewer import write_viewer_html

        write_viewer_html(args.html, scene, traj, target=path[-1, :3])
    out = summary(traj)
    if args.json:
        print_json(out)
    else:
        for key in ("status", "message", "duration_s", "samples", "max_tip_error", "min_clearance",
                    "min_self_clearance"):  # fmt: skip
            print(f"{key:18s}: {out[key]}")
    return exit_code(traj.success)


def summary(traj) -> dict:
    """The JSON summary of a track (no samples: those go to ``--out``)."""
    info = traj.info
    out = {
        "success": bool(traj.success),
        "status": traj.status,
        "message": traj.message,
        "duration_s": traj.duration,
        "samples": int(traj.t.size),
        "track_start_s": info.get("track_start_s"),
        "path_length": info.get("path_length"),
        "arc_length_done": info.get("arc_length_done"),
        "tolerance": info.get("tolerance"),
        "max_tip_error": float(traj.tip_error[traj.t >= info.get("track_start_s", 0.0)].max())
        if traj.t.size
        else None,
        "min_clearance": float(traj.clearance.min())
        if traj.t.size and np.isfinite(traj.clearance.min())
        else None,
        "min_self_clearance": float(np.min(traj.self_clearance))
        if traj.t.size
        and traj.self_clearance is not None
        and np.isfinite(np.min(traj.self_clearance))
        else None,
        "planning_time_s": info.get("planning_time_s"),
    }
    if "failure" in info:
        out["failure"] = info["failure"]
    return out
