"""``vgt servo``: the real-time servo on a pipe, one command per target line.

Reads tip targets from stdin, one a line: ``x y z`` or ``x y z nx ny nz``
(with an end-plate normal), numbers separated by spaces or commas; blank
lines and lines starting with ``#`` are skipped. For each target it writes
one command on stdout (flushed at once, so a controller can pipe through it)
as CSV with the columns of ``vgt move --out``: ``t``, ``l<module>_<k>`` for
every actuator, ``x<i>, y<i>, z<i>`` for every node, ``clearance`` (the
smallest member-surface distance to an obstacle, ``inf`` without one) and
``self_clearance`` (between members of modules two or more apart), with
``[loads] actuator_force_max`` ``force_margin`` (``actuator_force_max - max
|f|``), then ``tip_error`` and ``status``; the header first. A bad line ends the run
with exit code 2 and one line on stderr naming it (the commands before it
were written).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys

from .common import UsageError, load_scene_arg, positive_float

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """Register ``servo`` on the sub-parsers ``sub``."""
    p = sub.add_parser(
        "servo",
        help="stream tip targets on stdin, one servo command per line on stdout (CSV)",
        description="Read 'x y z' or 'x y z nx ny nz' lines on stdin; write one command per "
        "line as CSV with the columns of 'vgt move --out', then tip_error and status.",
    )
    p.add_argument(
        "--config", metavar="FILE", help="scene file (TOML); default: the paper's example"
    )
    p.add_argument(
        "--rate", type=positive_float, default=500.0, metavar="HZ", help="ticks per second (Hz)"
    )
    p.set_defaults(func=run)


def _target(line: str, number: int):
    """``(tip, normal or None)`` of one input line; UsageError naming the line."""
    fields = line.replace(",", " ").split()
    try:
        values = [float(v) for v in fields]
    except ValueError:
        values = []
    if len(values) not in (3, 6) or not all(math.isfinite(v) for v in values):
        raise UsageError(
            f"stdin line {number}: expected 3 or 6 finite numbers (x y z [nx ny nz]), "
            f"got {line.strip()!r}"
        )
    return values[:3], (values[3:] if len(values) == 6 else None)


def run(args: argparse.Namespace) -> int:
    """Servo every target of stdin; one CSV row per command on stdout."""
    from ..errors import InputError
    from ..motion import csv_columns
    from ..motion.clearance import sample_clearances
    from ..motion.servo import Servo

    scene = load_scene_arg(args)
    servo = Servo(scene, rate_hz=args.rate)
    out = csv.writer(sys.stdout, lineterminator="\n")
    limited = scene.loads is not None and scene.loads.actuator_force_max is not None
    out.writerow([*csv_columns(scene.n_modules, limited), "tip_error", "status"])
    sys.stdout.flush()
    number = 0
    while line := sys.stdin.readline():
        number += 1
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        tip, normal = _target(line, number)
        try:
            cmd = servo.step(tip, normal)
        except InputError as err:
            raise UsageError(f"stdin line {number}: {err}") from err
        # the measured pairs hold the least clearance whenever one is measured
        clear = cmd.clearance
        measured, own = (float(v) for v in sample_clearances(scene, cmd.actuators))
        if math.isinf(clear) and scene.obstacles:
            clear = measured
        forces = [] if cmd.force_margin is None else [cmd.force_margin]
        row = [cmd.t, *cmd.actuators.ravel(), *cmd.nodes.ravel(), clear, own, *forces]
        row.append(cmd.tip_error)
        out.writerow([repr(float(v)) if math.isfinite(v) else "inf" for v in row] + [cmd.status])
        sys.stdout.flush()
    return 0
