"""``vgt plan``: a final configuration whose tip reaches a target (or each of a CSV of targets)."""

from __future__ import annotations

import argparse
import math

import numpy as np

from .common import (
    UsageError,
    add_scene_options,
    exit_code,
    finite_float,
    fmt_vec,
    load_scene_arg,
    print_json,
    read_rows,
)

__all__ = ["SOLVERS", "add_parser", "read_targets", "run"]

#: Solvers of the paper's method (``--solver``): its Algorithm 1, or the structured solver.
SOLVERS = ("sqp", "fast")


def add_parser(sub) -> None:
    """Register ``plan`` on the sub-parsers ``sub``."""
    p = sub.add_parser("plan", help="plan a final configuration whose tip reaches a target")
    p.add_argument("--target", type=finite_float, nargs=3, metavar=("X", "Y", "Z"))
    p.add_argument("--targets", metavar="FILE.csv", help="batch: one target x,y,z per line")
    p.add_argument("--method", default="default", help="paper | default (default: default)")
    p.add_argument(
        "--solver",
        default=None,
        help="with --method paper: sqp (the paper's Algorithm 1, the default) or fast",
    )
    p.add_argument("--html", metavar="FILE", help="write a 3D viewer of the plan")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="processes for --targets (default: cores)",
    )
    add_scene_options(p)
    p.set_defaults(func=run)


def _check_args(args: argparse.Namespace) -> None:
    from ..planning.api import METHODS

    if args.method not in METHODS:
        raise UsageError(
            f"--method: unknown method {args.method!r} (expected {' or '.join(METHODS)})"
        )
    if args.solver is not None:
        if args.solver not in SOLVERS:
            raise UsageError(
                f"--solver: unknown solver {args.solver!r} (expected {' or '.join(SOLVERS)})"
            )
        if args.method != "paper":
            raise UsageError(f"--solver: applies to --method paper only, got {args.method!r}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers: expected an integer >= 1, got {args.workers}")
    if (args.target is None) == (args.targets is None):
        raise UsageError("plan: give exactly one of --target X Y Z or --targets FILE.csv")


def run(args: argparse.Namespace) -> int:
    """Plan for one target (or a CSV of targets) and print the result."""
    from ..api import plan

    _check_args(args)
    scene = load_scene_arg(args)
    if args.targets is not None:
        return _run_batch(scene, args)
    options = {} if args.solver is None else {"solver": args.solver}
    result = plan(scene, list(args.target), method=args.method, **options)
    if args.html:
        from ..viz.viewer import write_viewer_html

        write_viewer_html(args.html, scene, result.actuators, target=result.target)
    if args.json:
        print_json(result.to_json_dict())
    else:
        print(describe(result))
    return exit_code(result.success)


def describe(result) -> str:
    """A plan result as text, one field per line."""
    lines = [
        f"status     : {result.status} ({'success' if result.success else 'goal not met'})",
        f"message    : {result.message}",
        f"target     : {fmt_vec(result.target)}",
        f"tip        : {fmt_vec(result.tip)}",
        f"objective  : {result.objective:.10g}",
        f"iterations : {result.iterations}, solve time {1e3 * result.solve_time:.3f} ms, "
        f"max violation {result.max_violation:.3g}",
        "nodes      :",
        *(f"  O{i + 1} = {fmt_vec(p)}" for i, p in enumerate(result.nodes)),
    ]
    if result.actuators is not None:
        lines.append("actuators  :")
        lines += [f"  module {i + 1}: {fmt_vec(a)}" for i, a in enumerate(result.actuators)]
    if result.actuator_forces is not None:
        margin = "" if result.force_margin is None else f" (force margin {result.force_margin:.6g})"
        lines.append(f"forces     : axial, tension positive{margin}")
        lines += [f"  module {i + 1}: {fmt_vec(f)}" for i, f in enumerate(result.actuator_forces)]
    return "\n".join(lines)


# ------------------------------------------------------------------ --targets (batch)


def read_targets(path: str) -> np.ndarray:
    """Targets, shape (k, 3), from a CSV of ``x,y,z`` rows; a non-numeric first row is a header.

    Raises
    ------
    UsageError
        For a file that cannot be read, a row that is not three finite numbers,
        or a file with no targets.
    """
    out = []
    for line, row in enumerate(read_rows(path, "--targets"), start=1):
        try:
            vals = [float(c) for c in row]
        except ValueError as err:
            if line == 1:
                continue  # header
            raise UsageError(f"--targets: line {line} is not three numbers: {row}") from err
        if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
            raise UsageError(f"--targets: line {line} must hold three finite numbers, got {row}")
        out.append(vals)
    if not out:
        raise UsageError(f"--targets: no targets in {path}")
    return np.array(out)


def _paper_batch(scene, targets: np.ndarray, progress) -> tuple[list[str], np.ndarray]:
    from ..planning import plan_paper_batch
    from ..planning.api import actuator_verdicts, paper_problem

    paper_problem(scene, targets[0])  # checks the scene suits the paper's model
    res = plan_paper_batch(scene, targets, progress=progress)
    _, _, verdict = actuator_verdicts(scene, res.nodes)
    # a converged plan whose real actuators fail is not a success (as for single plans)
    status = [
        str(v) if s == "converged" and v != "ok" else str(s)
        for s, v in zip(res.status, verdict, strict=True)
    ]
    return status, res.tip


def _run_batch(scene, args: argparse.Namespace) -> int:
    """Plan every target of ``args.targets``; print a CSV table or one JSON object."""
    from .._progress import progress_bar

    targets = read_targets(args.targets)
    bar = progress_bar(len(targets), desc="planning", unit="target")

    def progress(done: int, total: int) -> None:
        bar.update(done - bar.n)

    if args.method == "paper" and args.solver is None:
        status, tips = _paper_batch(scene, targets, progress)
    else:
        from ..maps.many import plan_many

        options = {} if args.solver is None else {"solver": args.solver}
        results = plan_many(
            scene, targets, method=args.method, workers=args.workers, progress=progress, **options
        )
        status = [r.status for r in results]
        tips = np.array([r.tip for r in results])
    bar.close()
    ok = [s == "converged" for s in status]
    if args.json:
        print_json(
            {"targets": targets.tolist(), "status": status, "tip": tips.tolist(), "success": ok}
        )
    else:
        print("x,y,z,status,tip_x,tip_y,tip_z")
        for t, s, p in zip(targets, status, tips, strict=True):
            print(",".join([*(f"{v:.6g}" for v in t), s, *(f"{v:.6f}" for v in p)]))
    return exit_code(all(ok))
