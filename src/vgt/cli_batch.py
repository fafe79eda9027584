"""``vgt plan --targets FILE.csv``: many targets in one call, with a progress bar."""

from __future__ import annotations

import csv
import json
import math

import numpy as np

EXIT_OK, EXIT_GOAL_NOT_MET = 0, 1


def read_targets(path: str) -> np.ndarray:
    """Targets (k, 3) from a CSV of ``x,y,z`` rows; a non-numeric first row is a header."""
    from .cli import _UsageError

    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    except OSError as err:
        raise _UsageError(f"--targets: cannot read {path} ({err.strerror})") from err
    out = []
    for line, row in enumerate(rows, start=1):
        try:
            vals = [float(c) for c in row]
        except ValueError as err:
            if line == 1:
                continue  # header
            raise _UsageError(f"--targets: line {line} is not three numbers: {row}") from err
        if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
            raise _UsageError(f"--targets: line {line} must hold three finite numbers, got {row}")
        out.append(vals)
    if not out:
        raise _UsageError(f"--targets: no targets in {path}")
    return np.array(out)


def plan_targets_file(scene, args) -> int:
    """Plan every target of ``args.targets``; print a CSV table or one JSON object."""
    targets = read_targets(args.targets)
    from ._progress import progress_bar

    bar = progress_bar(len(targets), desc="planning", unit="target")
    if args.method == "paper":
        from .planning import plan_paper_batch
        from .planning.api import paper_problem

        paper_problem(scene, targets[0])  # checks the scene suits the paper's model
        res = plan_paper_batch(
            scene,
            targets,
            progress=lambda done, total: bar.update(done - bar.n),
        )
        from .planning.api import actuator_verdicts

        _, _, verdict = actuator_verdicts(scene, res.nodes)
        # a converged plan whose real actuators fail is not a success (as for single plans)
        status = [
            str(v) if s == "converged" and v != "ok" else str(s)
            for s, v in zip(res.status, verdict, strict=True)
        ]
        tips = res.tip
    else:
        from .planning import plan_many

        results = plan_many(
            scene,
            targets,
            method=args.method,
            workers=args.workers,
            progress=lambda done, total: bar.update(done - bar.n),
        )
        status = [r.status for r in results]
        tips = np.array([r.tip for r in results])
    bar.close()
    ok = [s == "converged" for s in status]
    if args.json:
        print(
            json.dumps(
                {"targets": targets.tolist(), "status": status, "tip": tips.tolist(), "success": ok}
            )
        )
    else:
        print("x,y,z,status,tip_x,tip_y,tip_z")
        for t, s, p in zip(targets, status, tips, strict=True):
            print(",".join([*(f"{v:.6g}" for v in t), s, *(f"{v:.6f}" for v in p)]))
    return EXIT_OK if all(ok) else EXIT_GOAL_NOT_MET
