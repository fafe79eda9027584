"""Timings of our planners for problem (17) against generic NLP solvers, in one process.

Run: ``python -m benchmarks.bench_planners [--quick]``. Every planner starts from
the same point, the paper's ``X_0`` generalised (``O_i = (800 i, 0, 0)``, all
multipliers 0.003 for Algorithm 1), and every answer is checked with
:class:`vgt.planning.PaperProblem` (largest violation, objective). Peers:
scipy SLSQP with exact gradients and Jacobians; CasADi IPOPT with the exact
Hessian; CasADi ``sqpmethod`` + qpOASES. CasADi peers are skipped, with a
note, when casadi is not installed (``pip install vgt[bench]``). The peers'
model-building time is not counted, only their solve.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
import warnings

import numpy as np
from scipy.optimize import minimize

import vgt
from vgt.planning import PaperProblem, plan_paper_batch, solve_paper_sqp
from vgt.planning.paper.data import OBSTACLE_CASES, paper_x0, scaling_problem
from vgt.planning.paper.data import PAPER_TARGETS as PAPER_TARGET_ARRAY
from vgt.planning.paper.fast import solve_paper_fast

try:
    import casadi as ca
except ImportError:  # optional peer
    ca = None

PAPER_TARGETS = [tuple(t) for t in PAPER_TARGET_ARRAY]
FEAS_TOL = 1e-6  # mm^2


# ------------------------------------------------------------------- planners
def run_fast(p):
    r = solve_paper_fast(p)
    return r.X, r.status == "converged"


def run_sqp(p):
    r = solve_paper_sqp(p, x0=paper_x0(p.n), lambda0=0.003, record_history=False)
    return r.X, r.status == "converged"


def run_slsqp(p, max_iter=500):
    cons = {"type": "ineq", "fun": p.constraints, "jac": p.jacobian}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = minimize(
            p.objective,
            paper_x0(p.n),
            jac=p.gradient,
            constraints=[cons],
            method="SLSQP",
            options={"maxiter": max_iter, "ftol": 1e-12},
        )
    return r.x, bool(r.success)


def casadi_solver(p, plugin):
    """Build (not timed) a CasADi solver for ``p``; return ``solve() -> (X, ok)``."""
    n = p.n
    X = ca.SX.sym("X", 3 * n)
    O = [X[3 * i : 3 * i + 3] for i in range(n)]
    D = [O[0]] + [O[i] - O[i - 1] for i in range(1, n)]
    ls2 = [ca.dot(d, d) for d in D]
    r = p.target - O[-1]
    f = ca.dot(r, r) + sum(float(p.weights[i]) * ls2[i] for i in range(n))
    g = [p.rod_max**2 - ls2[-1], ls2[0] - p.rod_min**2]
    g += [ls2[i + 1] - ls2[i] for i in range(n - 1)]
    for c, rad in zip(p.sphere_centers, p.sphere_radii, strict=True):
        g += [ca.dot(o - c, o - c) - rad**2 for o in O]
    nlp = {"x": X, "f": f, "g": ca.vertcat(*g)}
    if plugin == "ipopt":
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}
        opts["ipopt.max_iter"] = 3000
        S = ca.nlpsol("s", "ipopt", nlp, opts)
    else:
        opts = {
            "qpsol": "qpoases",
            "qpsol_options": {"printLevel": "none", "error_on_fail": False},
            "print_time": False,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "error_on_fail": False,
            "max_iter": 200,
        }
        S = ca.nlpsol("s", "sqpmethod", nlp, opts)
    x0 = paper_x0(n)

    def solve():
        sol = S(x0=x0, lbg=0, ubg=np.inf)
        return np.asarray(sol["x"]).ravel(), bool(S.stats()["success"])

    # one untimed warm-up solve with stdout silenced (qpOASES prints its banner there)
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            solve()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    return solve


# ------------------------------------------------------------------- harness
def timed(fn, reps):
    times, out = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def bench_case(name, problems, planners, reps, best=None):
    """Median time per plan (over problems and repetitions) and checked answers per planner."""
    rows = {}
    for pname, make in planners.items():
        if make is None:
            rows[pname] = None
            continue
        per, worst_gap, feasible, ok_all = [], 0.0, True, True
        for i, p in enumerate(problems):
            fn = make(p)
            t, (X, ok) = timed(fn, reps)
            per.append(t)
            f = p.objective(X)
            feasible &= p.max_violation(X) <= FEAS_TOL
            ok_all &= ok
            if best is not None:
                worst_gap = max(worst_gap, (f - best[i]) / abs(best[i]))
            rows.setdefault("_obj_" + pname, []).append(f)
        rows[pname] = (statistics.median(per), min(per), max(per), feasible, ok_all, worst_gap)
    return rows


def user_path(reps):
    """What a user pays: vgt.plan(method="paper", solver="fast") against the bare solve."""
    scene = vgt.paper_example()
    targets = [np.asarray(t, dtype=float) for t in PAPER_TARGETS]
    problems = [PaperProblem.paper_example(t) for t in targets]
    k = 200

    def per_call(fn):
        best = min(timed(lambda: [fn(i % 10) for i in range(k)], 1)[0] for _ in range(reps))
        return best / k

    t_plan = per_call(lambda i: vgt.plan(scene, targets[i], method="paper", solver="fast"))
    t_solve = per_call(lambda i: solve_paper_fast(problems[i]))
    print(
        f"\nvgt.plan(scene, target, method='paper', solver='fast') on the paper's targets, "
        f"with the chain ik and stroke verdict: {t_plan * 1e3:.4f} ms per call; the bare "
        f"solve_paper_fast: {t_solve * 1e3:.4f} ms (overhead {t_plan / t_solve:.2f}x the solve)"
    )


def fmt_ms(t):
    return f"{t * 1e3:.4f}" if t < 1e-3 else (f"{t * 1e3:.2f}" if t < 1 else f"{t * 1e3:.0f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, skip slow peers")
    args = ap.parse_args(argv)
    reps_small = 5 if args.quick else 21
    if ca is None:
        print(
            "note: casadi is not installed; the CasADi peers are skipped (pip install vgt[bench])"
        )

    def cas(plugin):
        return None if ca is None else (lambda p: casadi_solver(p, plugin))

    all_planners = {
        "fast": lambda p: lambda: run_fast(p),
        "alg1": lambda p: lambda: run_sqp(p),
        "slsqp": lambda p: lambda: run_slsqp(p),
        "ipopt": cas("ipopt"),
        "sqp+qpoases": cas("sqpmethod"),
    }
    names = list(all_planners)
    results = []

    paper = [PaperProblem.paper_example(t) for t in PAPER_TARGETS]
    best_paper = [p.objective(p.closed_form_optimum()) for p in paper]
    results.append(
        ("paper 10 targets, n=3", bench_case("paper", paper, all_planners, reps_small, best_paper))
    )
    obst = [PaperProblem.paper_example(t, spheres=[(c, r)]) for c, r, t, _ in OBSTACLE_CASES]
    best_obst = [b for *_, b in OBSTACLE_CASES]
    results.append(
        ("obstacle-active, n=3", bench_case("obst", obst, all_planners, reps_small, best_obst))
    )
    best_known = {1000: 6421696.57}
    for n in (100, 300, 1000):
        p = scaling_problem(n)
        reps = 5 if n <= 300 else 3
        planners = {"fast": all_planners["fast"], "ipopt": all_planners["ipopt"]}
        if n == 100 and not args.quick:
            planners.update(alg1=all_planners["alg1"], slsqp=all_planners["slsqp"])
            planners["sqp+qpoases"] = all_planners["sqp+qpoases"]
        reps_n = {
            k: (1 if k in ("alg1", "slsqp", "sqp+qpoases") or n == 1000 else reps) for k in planners
        }
        rows = {}
        for k, make in planners.items():
            rows.update(bench_case(f"n={n}", [p], {k: make}, reps_n[k]))
        for k in names:
            rows.setdefault(k, "skipped")
        objs = [v[0] for key, v in rows.items() if key.startswith("_obj_")]
        best_f = min([best_known.get(n, np.inf), *objs])
        for k in names:
            if isinstance(rows[k], tuple):
                f = rows["_obj_" + k][0]
                rows[k] = (*rows[k][:5], (f - best_f) / best_f)
        results.append((f"n={n} (obstacle-active)", rows))

    # batch of 10,000 paper-problem targets (closed form certified for each)
    rng = np.random.default_rng(2015)
    K = 10_000
    # the paper's range of targets: x in [2200, 2600], y and z in [-150, 150] (mm)
    targets = rng.uniform([2200.0, -150.0, -150.0], [2600.0, 150.0, 150.0], (K, 3))
    scene = vgt.paper_example()  # the paper's sphere (400, 400, 400), radius 300
    tb, batch = timed(lambda: plan_paper_batch(scene, targets), 5)
    one = [PaperProblem.paper_example(t) for t in targets[:200]]
    t_loop, _ = timed(lambda: [solve_paper_fast(p) for p in one], 3)

    print("\nMedian time per plan, ms; (ratio) = peer time / fast time")
    header = f"{'case':28s}" + "".join(f"{k:>26s}" for k in names)
    print(header)
    print("-" * len(header))
    for case, rows in results:
        line = f"{case:28s}"
        fast_t = rows["fast"][0]
        for k in names:
            v = rows[k]
            if v is None or v == "skipped":
                line += f"{'-':>26s}"
                continue
            ratio = v[0] / fast_t
            rtxt = f"{ratio:.0f}x" if ratio >= 10 else f"{ratio:.2g}x"
            cell = fmt_ms(v[0]) + ("" if k == "fast" else f" ({rtxt})")
            if not v[3]:
                cell += " INFEAS"
            elif v[5] > 1e-6:
                cell += f" +{100 * v[5]:.2g}%"
            if not v[4]:
                cell += "*"
            line += f"{cell:>26s}"
        print(line)
    print(
        "  +x% = objective worse than the best known by x%; INFEAS = max violation > 1e-6 mm^2;\n"
        "  * = the solver did not report success on every problem; '-' = not run (see notes)."
    )
    print(
        f"\nbatch of {K:,} paper-problem targets: {tb:.4f} s "
        f"({tb / K * 1e6:.2f} us per target; all converged: {bool(batch.success.all())}; "
        f"closed form certified for {int(batch.closed_form.sum())}); "
        f"a Python loop of solve_paper_fast: {t_loop / len(one) * 1e6:.1f} us per target"
    )
    user_path(reps_small)
    for case, rows in results[1:2]:
        print(f"\n{case}: objectives per planner (best known {best_obst})")
        for k in names:
            if "_obj_" + k in rows:
                print(f"  {k:12s} {[round(f, 3) for f in rows['_obj_' + k]]}")

    print(
        "\nfast solver's banded interior-point path alone (single-contact closed forms off, "
        "use_single_contact=False):\niterations and time per iteration vs n"
    )
    print(
        f"{'n':>6s} {'starts':>7s} {'iters/start':>12s} {'ms/iter':>9s} "
        f"{'us/iter/n':>10s} {'ms/plan':>9s}"
    )
    for n in (10, 30, 100, 300, 1000):
        p = scaling_problem(n)
        t, r = timed(
            lambda p=p: solve_paper_fast(p, use_single_contact=False), 3 if n < 1000 else 2
        )
        it, st = r.iterations, r.diagnostics["starts"]
        print(
            f"{n:6d} {st:7d} {it / st:12.1f} {t / it * 1e3:9.3f} {t / it / n * 1e6:10.2f} "
            f"{t * 1e3:9.2f}   objective {r.objective:.2f} ({r.status})"
        )
    print(
        "\nnotes: Algorithm 1 (dense QP via DAQP, eigen-safeguard) and SLSQP are run at n=100"
        " once and not beyond;\nCasADi sqpmethod + qpOASES at n=100 once (the issue measured 15.6 s"
        " to its iteration limit)."
    )


if __name__ == "__main__":
    main()
