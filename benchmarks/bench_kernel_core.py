"""The structured planner's hot paths on the Cython core, for a before/after of a kernel change.

Run ``python -m benchmarks.bench_kernel_core [--rounds R] [--save FILE]`` from the repository
root, with ``PYTHONPATH`` pointing at the ``src`` whose compiled kernels are measured. Groups:

- ``3-6 mixed``: :func:`vgt.plan` on 20 seeded 3-6 module scenes with 1-3 mixed obstacles
  (``bench_physical_speed.mixed_cases``);
- ``n=20``, ``n=40``: 4 and 3 chains of 20 and 40 modules among 3 spheres
  (``bench_physical_speed.sphere_cases``; from 40 modules the lifted QP and the Riccati
  interior point; the first seeded n=40 case is left out: it ends in the SLSQP fallback);
- ``curled``: 3 chains of 15-21 modules curled beside themselves (self-clearance rows);
- ``paper``: ``vgt.plan(method="paper", solver="fast")`` on the paper's ten targets (us).

Each group's plans are timed ``--rounds`` times (default 3) and the median over the rounds
of each case's time is taken; a group's figure is the median over its cases. The yardstick
(``benchmarks/yardstick.py``) is timed in this process before and after, and ``x yard`` is
the group's median over its mean. ``--save`` writes every plan's actuators and objective
to an ``.npz``, so that two builds' plans can be compared (``--compare FILE``: the largest
difference of actuators, in mm, and whether every status agrees).

``--kernels``: instead, every call the structured planner makes into ``vgt.kernels.sqp_terms``,
``lifted``, ``riccati`` and the compiled chain model's kernels while it plans the 3-6 mixed and
n=40 groups once is recorded, then each recorded call is replayed ``--repeats`` times (default
20); printed are each kernel's calls and its median time per call (us) over ``--rounds``
replays, and the sum per plan, against the yardstick.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import vgt
from vgt.planning.warm import warm_up

from benchmarks.bench_physical_speed import curled_cases, mixed_cases, sphere_cases


def _groups():
    return [
        ("3-6 mixed", mixed_cases(20)),
        ("n=20", sphere_cases(20, 4)),
        # the first seeded n=40 case falls back to SLSQP (10 s of scipy, not of the kernels)
        ("n=40", sphere_cases(40, 4)[1:]),
        ("curled", curled_cases(3)),
    ]


def _time_group(cases, rounds: int):
    times = np.empty((rounds, len(cases)))
    plans = []
    for r in range(rounds):
        for i, (scene, target, _) in enumerate(cases):
            t0 = time.perf_counter()
            res = vgt.plan(scene, target)
            times[r, i] = time.perf_counter() - t0
            if r == 0:
                plans.append(res)
    return float(np.median(np.median(times, axis=0))), plans


def _paper_us(rounds: int, repeats: int = 200) -> float:
    from vgt.planning.paper.data import PAPER_TARGETS

    scene = vgt.paper_example()
    targets = [np.asarray(t, dtype=float) for t in PAPER_TARGETS]
    per = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeats):
            for t in targets:
                vgt.plan(scene, t, method="paper", solver="fast")
        per.append(1e6 * (time.perf_counter() - t0) / (repeats * len(targets)))
    return float(np.median(per))


class _Recorder:
    """Stands for a module (or a module's namespace of kernels): records each call."""

    def __init__(self, target, names, calls):
        self._target, self._names, self._calls = target, names, calls

    def __getattr__(self, name):
        fn = getattr(self._target, name)
        if name not in self._names or not callable(fn):
            return fn

        def call(*args, **kwargs):
            self._calls.append((name, fn, args, kwargs))
            return fn(*args, **kwargs)

        return call


def _record(groups):
    """Plan each case once with the kernels' calls recorded; the calls and the plan count."""
    from vgt.kernels import lifted, riccati, sqp_terms
    from vgt.planning.physical import compiled_model, lifted_qp, structured_sqp

    calls: list = []
    saved = []
    for mod, attr, target in (
        (structured_sqp, "sqp_terms", sqp_terms),
        (structured_sqp, "lifted", lifted),
        (lifted_qp, "lifted", lifted),
        (lifted_qp, "riccati", riccati),
    ):
        saved.append((mod, attr, getattr(mod, attr)))
        names = {n for n in dir(target) if not n.startswith("_")}
        setattr(mod, attr, _Recorder(target, names, calls))
    names = (
        "point_rates", "point_second", "point_values", "pose_values", "point_jacobians",
        "tip_normal_terms", "weighted_hessian", "clearance_world", "kernel_polish_tip",
        "lagrangian_curvature", "merit_terms", "trial_point", "kernel_line_search",
    )  # fmt: skip
    for name in names:
        fn = getattr(compiled_model, name)
        saved.append((compiled_model, name, fn))
        setattr(compiled_model, name, getattr(_Recorder(compiled_model, {name}, calls), name))
    try:
        count = 0
        for _, cases in groups:
            for scene, target, _ in cases:
                vgt.plan(scene, target)
                count += 1
    finally:
        for mod, attr, val in saved:
            setattr(mod, attr, val)
    return calls, count


def kernels(rounds: int, repeats: int) -> None:
    """Replay the recorded kernel calls (``--kernels``)."""
    from benchmarks.yardstick import yardstick

    warm_up()
    groups = [g for g in _groups() if g[0] in ("3-6 mixed", "n=40")]
    for _, cases in groups:
        vgt.plan(*cases[0][:2])
    calls, plans = _record(groups)
    yard_before = yardstick()
    per: dict[str, list[float]] = {}
    counts: dict[str, int] = {}
    for _ in range(rounds):
        total: dict[str, float] = {}
        for name, fn, args, kwargs in calls:
            t0 = time.perf_counter()
            for _ in range(repeats):
                fn(*args, **kwargs)
            total[name] = total.get(name, 0.0) + (time.perf_counter() - t0) / repeats
        for name, t in total.items():
            per.setdefault(name, []).append(t)
    for name, _, _, _ in calls:
        counts[name] = counts.get(name, 0) + 1
    yard = 0.5 * (yard_before + yardstick())
    print(f"{'kernel':26s} {'calls':>6s} {'us/call':>9s} {'us/plan':>9s} {'plan x yard':>12s}")
    whole = 0.0
    for name in sorted(per, key=lambda k: -np.median(per[k])):
        t = float(np.median(per[name]))
        whole += t
        print(
            f"{name:26s} {counts[name]:6d} {1e6 * t / counts[name]:9.2f} {1e6 * t / plans:9.1f} "
            f"{t / plans / yard:12.4f}"
        )
    print(
        f"all recorded calls: {1e6 * whole / plans:.1f} us per plan ({plans} plans), "
        f"{whole / plans / yard:.4f} x the yardstick ({1e3 * yard:.2f} ms)"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--save", default="")
    ap.add_argument("--compare", default="")
    ap.add_argument("--kernels", action="store_true")
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args(argv)
    if args.kernels:
        kernels(args.rounds, args.repeats)
        return 0
    from benchmarks.yardstick import yardstick

    warm_up()
    groups = _groups()
    for _, cases in groups:  # first calls (imports, solver loads) outside the timings
        vgt.plan(*cases[0][:2])
    yard_before = yardstick()
    rows, saved = [], {}
    for label, cases in groups:
        med, plans = _time_group(cases, args.rounds)
        rows.append((label, len(cases), 1e3 * med, med))
        for i, res in enumerate(plans):
            key = f"{label}/{i}"
            saved[key + "/act"] = np.asarray(res.actuators, dtype=float)
            saved[key + "/status"] = np.array(res.status)
    paper = _paper_us(args.rounds)
    yard = 0.5 * (yard_before + yardstick())
    print(f"{'group':10s} {'n':>3s} {'median ms':>10s} {'x yard':>8s}")
    for label, count, ms, med in rows:
        print(f"{label:10s} {count:3d} {ms:10.2f} {med / yard:8.3f}")
    print(f"{'paper':10s} {10:3d} {paper:9.1f}us {1e-6 * paper / yard:8.4f}")
    print(f"yardstick {1e3 * yard:.2f} ms (mean of before and after)")
    if args.save:
        np.savez(args.save, **saved)
    if args.compare:
        other = np.load(args.compare)
        worst, same = 0.0, True
        for key, val in saved.items():
            if key.endswith("/act"):
                a, b = val, other[key]
                worst = max(worst, float(np.max(np.abs(a - b))) if a.size else 0.0)
            else:
                same &= str(val) == str(other[key])
        print(
            f"against {args.compare}: largest actuator difference {worst:.3g} mm, "
            f"statuses {'all equal' if same else 'DIFFER'}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
