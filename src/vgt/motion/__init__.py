"""Motion over time: continuously certified clear paths, timed, sampled.

::

    from vgt.motion import plan_motion, smooth_motion, track
    motion = plan_motion(scene, start, goal, rate_hz=50)  # start, goal (n, 3); stops at waypoints
    smooth = smooth_motion(scene, start, goal)  # C2 curve, TOPP-RA and bounded jerk, no stop
    traj = track(scene, path)  # the tip along a polyline (k, 3) or (k, 6)
    traj.write_csv("track.csv"); motion.write_json("motion.json")

Needs the optional extra ``motion`` (Ruckig; TOPP-RA and OMPL for the smooth
motion, its sampling fallback and tracking). The smooth and tracking modules
are imported when first used.
"""

from __future__ import annotations

from .clearance import SegmentCertificate, certify_segment, clearance, margin, stroke_margin
from .core import MOTION_STATUS_MESSAGES, Motion, MoveResult, csv_columns, move, plan_motion
from .path import PathResult, find_path
from .timing import StraightMove, time_optimal_duration

_LAZY = {
    "smooth_motion": "smooth",
    "track": "tracking",
    "TrackOptions": "tracking",
    "Trajectory": "trajectory",
    "find_detour": "detour",
    "sample_path": "sampling",
    "Servo": "servo",
    "ServoCommand": "servo",
    "ServoOptions": "servo",
    "ServoStep": "servo",
}


def __getattr__(name: str):
    """Import the trajectory modules (TOPP-RA, OMPL, qpsolvers users) on first use."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "MOTION_STATUS_MESSAGES",
    "Motion",
    "MoveResult",
    "PathResult",
    "SegmentCertificate",
    "Servo",
    "ServoCommand",
    "ServoOptions",
    "ServoStep",
    "StraightMove",
    "TrackOptions",
    "Trajectory",
    "certify_segment",
    "clearance",
    "csv_columns",
    "find_detour",
    "find_path",
    "margin",
    "move",
    "plan_motion",
    "sample_path",
    "smooth_motion",
    "stroke_margin",
    "time_optimal_duration",
    "track",
]
