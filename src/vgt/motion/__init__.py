"""Motion over time: a continuously certified clear path, timed with Ruckig, sampled.

::

    from vgt.motion import plan_motion
    motion = plan_motion(scene, start, goal, rate_hz=50)   # start, goal: (n, 3)
    motion.write_csv("motion.csv"); motion.write_json("motion.json")

Needs the optional extra ``motion`` (Ruckig).
"""

from __future__ import annotations

from .clearance import SegmentCertificate, certify_segment, clearance, margin, stroke_margin
from .core import MOTION_STATUS_MESSAGES, Motion, csv_columns, move, plan_motion
from .path import PathResult, find_path
from .timing import StraightMove, time_optimal_duration

__all__ = [
    "MOTION_STATUS_MESSAGES",
    "Motion",
    "PathResult",
    "SegmentCertificate",
    "StraightMove",
    "certify_segment",
    "clearance",
    "csv_columns",
    "find_path",
    "margin",
    "move",
    "plan_motion",
    "stroke_margin",
    "time_optimal_duration",
]
