"""The structured physical planner against today's SLSQP planner and IPOPT, in one process.

Run ``python -m benchmarks.bench_physical_speed [--quick]`` from the repository root. Planners:

``auto``
    :func:`vgt.plan` with its defaults: the proofs, then the structured
    SQP on compiled chain kernels from a few starts, the SLSQP planner as the
    last resort (its share is the ``fallbk`` column).
``reference``
    The SLSQP planner alone,
    :class:`vgt.planning.physical.planner.SLSQPPlanner` (what
    ``vgt.plan(..., solver="slsqp")`` runs after the proofs: scipy SLSQP,
    BFGS Hessian, dense QPs, every member x obstacle pair a row).
``condensed``
    ``auto`` with the condensed (dense) QP on every chain length, for chains
    of ``structured_sqp.LIFTED_MIN_MODULES`` modules or more (there ``auto``
    solves the lifted QP with the Riccati interior point, ``vgt.kernels.riccati``).
``ipopt``
    A generic NLP on the same formulation: IPOPT through CasADi (``bench``
    extra), the objective, tip equality and every clearance row of
    :class:`~vgt.planning.physical.problem.PhysicalProblem` as callbacks with
    their analytic Jacobians, limited-memory Hessian, one solve from the
    start configuration (no strategies, 30 s cap, n <= 40); success as for
    the planners, from the from-scratch check. Model building is timed.

Cases (seeded witness scenes built as in ``tests/test_physical_random_scenes.py``:
a hidden in-stroke configuration whose truss every obstacle clears, so a
valid plan exists):

- ``3-6 mixed``: 3-6 modules, 1-3 obstacles of mixed shapes;
- ``n=N 3 spheres`` for N in 5, 10, 20, 40, 80, 160 (no SLSQP reference at 160);
- ``caged``: the target inside a closed box of six slabs (family d of
  ``bench_hard_scenes.py``); success there means refused, never converged;
- ``narrow``: the narrow passages of ``bench_hard_scenes.py`` (family a);
- ``curled 15-21``: no obstacles, 15-21 modules, members of radius 5 and
  ``self_clearance`` 20, the target the tip of a witness curled back beside
  itself (every module bent by the same share of its stroke, the bend direction
  turning slowly: a helix), the witness clear of itself by 20 but by less than
  a batten (:func:`curled_cases`), planned from the straight start.

The yardstick (:mod:`benchmarks.yardstick`, the SLSQP rod problem the issues'
speed bars are stated against) is timed in this process before the groups and
after them; ``x yard`` is a planner's median over the mean of the two.

``--only refusals``: verdicts on boxes of targets mostly out of reach (the
paper's arm and sphere, n = 3 and 5) and on targets in closed cages smaller
than the end plate: counts and median times of the reached, proved and
searched answers, the p90 of refusals against the SLSQP rod yardstick
(``benchmarks/yardstick.py``, timed in this process) and targets per second.

Columns: success share, median and p90 time per plan (ms), median SQP
iterations, median time per iteration (ms), the number of the structured planner's
plans answered by its SLSQP fallback (``fallbk``) and by the exact solve from
the start configuration alone (``direct``), and ``ratio`` = that planner's median
/ the default (``auto``) median. Every success of every planner is re-checked by the truss
oracle (``tests/support/physical_oracle.py``); ``false`` counts successes that fail it
(and, for ``caged``, any success at all). For ``curled``, a line gives the least
adjacent-module clearance of ``auto``'s plans (``PhysicalCheck.min_adjacent_clearance``:
pairs the planners have no rows for).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import vgt
from vgt.planning import DefaultOptions
from vgt.planning.physical import structured_sqp
from vgt.planning.physical.check import check_configuration
from vgt.planning.physical.planner import SLSQPPlanner
from vgt.planning.physical.problem import PhysicalProblem
from vgt.planning.warm import warm_up

from tests.support.physical_oracle import independent_check, random_case


def mixed_cases(count: int, seed: int = 2024):
    """3-6 modules, 1-3 mixed obstacles."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        c = random_case(rng, n_modules=int(rng.integers(3, 7)))
        if 1 <= len(c.scene.obstacles) <= 3:
            out.append((c.scene, c.target, False))
    return out


def sphere_cases(n: int, count: int, seed: int = 7):
    """``n`` modules, exactly 3 spheres."""
    rng = np.random.default_rng([seed, n])
    out = []
    while len(out) < count:
        c = random_case(rng, n_modules=n, kinds=("sphere",))
        if len(c.scene.obstacles) == 3:
            out.append((c.scene, c.target, False))
    return out


def hard_cases(family: str, count: int, kind: str | None = None, seed: int = 7):
    """Cases of ``bench_hard_scenes.py`` (``kind`` filters the sub-kind)."""
    from benchmarks.bench_hard_scenes import make_cases

    cases = make_cases(family, 4 * count if kind else count, seed)
    picked = [c for c in cases if kind is None or c.kind == kind][:count]
    return [(c.scene, c.target, c.witness is None) for c in picked]


def _helix(scene, bend: float, turn: float) -> np.ndarray:
    """Every module bent by ``bend`` of its half stroke, the bend turning ``turn`` rad a module."""
    g = scene.module
    mid, half = 0.5 * (g.actuator_min + g.actuator_max), 0.5 * (g.actuator_max - g.actuator_min)
    phi = turn * np.arange(scene.n_modules)[:, None] + 2 * np.pi * np.arange(3)[None, :] / 3
    return mid + bend * half * np.cos(phi)


def curled_cases(count: int, seed: int = 23):
    """15-21 modules curled beside themselves: witnesses clear of themselves by 20 to L + 20."""
    from dataclasses import replace

    from vgt.truss import self_clearance

    rng = np.random.default_rng(seed)
    base = vgt.paper_example()
    paper = replace(base.paper, weights=float(base.paper.weights[0]))
    planner = replace(base.planner, member_radius=5.0, self_clearance=20.0)
    out = []
    while len(out) < count:
        n = int(rng.integers(15, 22))
        scene = replace(base, n_modules=n, paper=paper, obstacles=(), planner=planner)
        act = _helix(scene, rng.uniform(0.8, 1.0), rng.uniform(0.0, 0.04))
        own = float(self_clearance(scene.module, act, 5.0))
        if 20.0 < own < scene.module.batten + 20.0:
            out.append((scene, vgt.fk(scene, act).tip, False))
    return out


# ----------------------------------------------------------------------------- IPOPT


def _callbacks():
    import casadi as ca

    class Jac(ca.Callback):
        def __init__(self, name, fun, nx, m, opts):
            ca.Callback.__init__(self)
            self.fun, self.nx, self.m = fun, nx, m
            self.construct(name, opts)

        def get_n_in(self):
            return 2

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(self.nx, 1) if i == 0 else ca.Sparsity(self.m, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(self.m, self.nx)

        def eval(self, arg):
            return [np.asarray(self.fun(np.asarray(arg[0]).ravel())).reshape(self.m, self.nx)]

    class Fun(ca.Callback):
        def __init__(self, name, fun, jac, nx, m):
            ca.Callback.__init__(self)
            self.fun, self.jac, self.nx, self.m = fun, jac, nx, m
            self.construct(name, {})

        def get_n_in(self):
            return 1

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(self.nx, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(self.m, 1)

        def eval(self, arg):
            return [np.asarray(self.fun(np.asarray(arg[0]).ravel())).reshape(self.m, 1)]

        def has_jacobian(self):
            return True

        def get_jacobian(self, name, inames, onames, opts):
            self._jac = Jac(name, self.jac, self.nx, self.m, opts)
            return self._jac

    return ca, Fun


def plan_ipopt(scene, target):
    """One IPOPT solve of the exact problem from the start; (success, iterations, seconds)."""
    t0 = time.perf_counter()
    ca, Fun = _callbacks()
    g = scene.module
    prob = PhysicalProblem(scene, target, margin=1e-6 * g.batten)
    prob.start = np.clip(prob.start, g.actuator_min, g.actuator_max)
    nx = 3 * scene.n_modules
    obj = prob.solver_objective("exact")
    m_in = prob.n_inequalities

    def cons(y):
        return np.concatenate([prob.tip_constraint(y), prob.inequality(y)])

    def cons_jac(y):
        return np.vstack([prob.tip_constraint_jac(y), prob.inequality_jac(y)])

    f = Fun("f", lambda y: [obj(y)[0]], lambda y: obj(y)[1][None, :], nx, 1)
    c = Fun("c", cons, cons_jac, nx, 3 + m_in)
    x = ca.MX.sym("y", nx)
    solver = ca.nlpsol(
        "s",
        "ipopt",
        {"x": x, "f": f(x), "g": c(x)},
        {
            "ipopt.print_level": 0,
            "print_time": 0,
            "ipopt.sb": "yes",
            "ipopt.hessian_approximation": "limited-memory",
            "ipopt.max_iter": 300,
            "ipopt.tol": 1e-8,
            "ipopt.max_cpu_time": 30.0,
            "ipopt.max_wall_time": 30.0,
        },
    )
    y0 = np.clip(prob.to_y(prob.start), 0.0, 1.0)
    sol = solver(
        x0=y0,
        lbx=np.zeros(nx),
        ubx=np.ones(nx),
        lbg=np.zeros(3 + m_in),
        ubg=np.concatenate([np.zeros(3), np.full(m_in, np.inf)]),
    )
    xs = prob.to_x(np.asarray(sol["x"]).ravel())
    dt = time.perf_counter() - t0
    iters = int(solver.stats().get("iter_count", 0))
    try:
        ok = not check_configuration(scene, target, xs).violations
    except Exception:  # an unassemblable end point is a failure
        ok = False
    return ok, iters, dt, xs.reshape(scene.n_modules, 3)


# ----------------------------------------------------------------------------- runs


def _plan_slsqp(scene, target):
    """The SLSQP planner without the proofs before it (the ``reference`` column)."""
    return SLSQPPlanner(scene, target, DefaultOptions(solver="slsqp").slsqp).plan()


def _plan_once(planner: str, scene, target):
    """(success, iterations, seconds, actuators, fell back, answered by the direct solve)."""
    if planner == "ipopt":
        success, it, dt, x = plan_ipopt(scene, target)
        return success, it, dt, x, False, False
    t0 = time.perf_counter()
    if planner == "reference":
        res = _plan_slsqp(scene, target)
    elif planner == "condensed":
        lifted_from = structured_sqp.LIFTED_MIN_MODULES
        structured_sqp.LIFTED_MIN_MODULES = 10**9
        try:
            res = vgt.plan(scene, target)
        finally:
            structured_sqp.LIFTED_MIN_MODULES = lifted_from
    else:
        res = vgt.plan(scene, target, solver=planner)
    dt = time.perf_counter() - t0
    direct = res.diagnostics.get("strategy") == "exact from start"
    fell = bool(res.diagnostics.get("fallback"))
    return res.success, res.iterations, dt, res.actuators, fell, direct


def run(planners: list[str], cases) -> dict[str, dict]:
    """Plan every case with every planner, interleaved (one case, then every planner).

    Interleaving puts every planner under the same machine load, so the
    ratios hold even when other jobs share the cores.
    """
    rec = {
        p: {"t": [], "it": [], "ok": 0, "false": 0, "fallback": 0, "direct": 0, "adjacent": []}
        for p in planners
    }
    for scene, target, impossible in cases:
        for p in planners:
            success, it, dt, x, fell, direct = _plan_once(p, scene, target)
            r = rec[p]
            r["t"].append(1e3 * dt)
            r["it"].append(max(it, 1))
            r["fallback"] += fell
            r["direct"] += direct
            if impossible:
                r["ok"] += not success
                r["false"] += success
            elif success:
                r["ok"] += 1
                r["false"] += not independent_check(scene, target, x).passes(scene)
                chk = check_configuration(scene, target, x, check_tip=False)
                r["adjacent"].append(chk.min_adjacent_clearance)
    out = {}
    for p, r in rec.items():
        t, it = np.array(r["t"]), np.array(r["it"], dtype=float)
        out[p] = {
            "count": len(cases),
            "rate": r["ok"] / max(1, len(cases)),
            "median": float(np.median(t)),
            "p90": float(np.percentile(t, 90)),
            "iters": float(np.median(it)),
            "per_iter": float(np.median(t / it)),
            "false": r["false"],
            "fallback": r["fallback"],
            "direct": r["direct"],
            "adjacent": min(r["adjacent"], default=float("inf")),
        }
    return out


def paper_path(repeats: int = 2000) -> str:
    """Per call of ``vgt.plan(method="paper", solver="fast")`` on the paper's ten targets.

    Against the same solve with the problem built from scratch and the ik done
    by the batched numpy functions (``chain_ik`` on a batch of one), and the
    bare solve; and per target of ``plan_paper_batch`` on the ten targets
    (all closed form: one kernel call, no per-target solve).
    """
    import vgt
    from vgt.chain import chain_ik
    from vgt.module import stroke_margin
    from vgt.planning import plan_paper_batch
    from vgt.planning.paper.data import PAPER_TARGETS
    from vgt.planning.paper.fast import solve_paper_fast
    from vgt.planning.paper.scene_problem import build_paper_problem, paper_problem

    scene = vgt.paper_example()
    targets = [np.asarray(t, dtype=float) for t in PAPER_TARGETS]
    problems = [paper_problem(scene, t) for t in targets]

    def per_call(fn) -> float:
        fn()
        t0 = time.perf_counter()
        for _ in range(repeats // len(targets)):
            fn()
        return 1e6 * (time.perf_counter() - t0) / (repeats // len(targets) * len(targets))

    cheap = per_call(lambda: [vgt.plan(scene, t, method="paper", solver="fast") for t in targets])

    def numpy_path_once():
        for t in targets:
            res = solve_paper_fast(build_paper_problem(scene, t))
            stroke_margin(scene.module, chain_ik(scene.module, res.nodes[None])).min()

    numpy_path = per_call(numpy_path_once)
    bare = per_call(lambda: [solve_paper_fast(p) for p in problems])
    stacked = np.array(targets)
    batch = per_call(lambda: plan_paper_batch(scene, stacked))
    return (
        f"paper path, 10 targets: vgt.plan(method='paper', solver='fast') {cheap:.1f} us per call "
        f"(with ik and stroke verdict); problem built afresh + numpy ik {numpy_path:.1f} us "
        f"({numpy_path / cheap:.1f}x); bare solve_paper_fast {bare:.1f} us ({cheap / bare:.2f}x); "
        f"plan_paper_batch {batch:.1f} us per target"
    )


def refusal_box(n: int, count: int, seed: int = 0):
    """The paper's arm (one sphere) with ``n`` modules, ``count`` targets mostly out of reach.

    Uniform in the box ``[0.55, 0.9] x [-0.15, 0.15]^2`` times ``n (2 l + s)``:
    about a third reachable, the rest beyond the stroke, inside or behind the sphere.
    """
    paper = vgt.paper_example()
    weights = dataclasses.replace(paper.paper, weights=np.float64(0.01))
    scene = paper if n == 3 else dataclasses.replace(paper, n_modules=n, paper=weights)
    big = n * (2.0 * scene.module.longeron + scene.module.joint_offset)
    lo, hi = big * np.array([0.55, -0.15, -0.15]), big * np.array([0.9, 0.15, 0.15])
    targets = np.random.default_rng([seed, n]).uniform(lo, hi, (count, 3))
    return [(scene, t, False) for t in targets]


def small_cages(count: int, seed: int = 3):
    """Targets in closed cages of half side 100-250, below the end plate's circumradius 274."""
    from tests.support.physical_oracle import cage_walls, random_rotation

    rng = np.random.default_rng(seed)
    base = vgt.paper_example().module
    planner = vgt.scene.PlannerOptions(clearance=5.0, member_radius=5.0)
    out = []
    for _ in range(count):
        n = int(rng.integers(3, 6))
        act = rng.uniform(base.actuator_min + 20.0, base.actuator_max - 20.0, (n, 3))
        target = vgt.chain.chain_fk(base, act).tip
        walls = cage_walls(target, rng.uniform(100.0, 250.0), rng.uniform(20.0, 50.0),
                           random_rotation(rng))  # fmt: skip
        out.append((vgt.Scene(base, n, planner=planner, obstacles=tuple(walls)), target, True))
    return out


def refusals(quick: bool) -> None:
    """Verdicts on boxes mostly out of reach and on small cages, against the yardstick."""
    from benchmarks.yardstick import yardstick

    count = 40 if quick else 150
    groups = [(f"box n={n}, 1 sphere", refusal_box(n, count)) for n in (3, 5)]
    groups.append(("cage < end plate", small_cages(6 if quick else 20)))
    for cases in groups:
        vgt.plan(cases[1][0][0], cases[1][0][1])
    head = (
        f"{'case':20s} {'n':>4s} {'reached':>8s} {'median':>8s} {'proved':>7s} {'median':>8s} "
        f"{'searched':>8s} {'median':>8s} {'p90':>8s} {'yardstick':>9s} {'refusal p90/yd':>15s} "
        f"{'targets/s':>9s}"
    )
    print(head)
    print("-" * len(head))
    for label, cases in groups:
        rows: dict[str, list[float]] = {"reached": [], "proof": [], "search": []}
        # the yardstick timed between every 25 plans (5 solves each), its median over the
        # group: the machine's load moves within a group
        yard: list[float] = []
        for k, (scene, target, _) in enumerate(cases):
            if k % 25 == 0:
                yard.append(yardstick(5))
            t0 = time.perf_counter()
            res = vgt.plan(scene, target)
            dt = time.perf_counter() - t0
            key = "reached" if res.success else res.diagnostics["planner"]
            rows["proof" if key == "proof" else key if key == "reached" else "search"].append(dt)
        yard.append(yardstick(5))
        ys = float(np.median(yard))
        refused = np.array(rows["proof"] + rows["search"])
        total = sum(sum(v) for v in rows.values())

        def med(v):
            return f"{1e3 * np.median(v):8.2f}" if v else f"{'':>8s}"

        p90 = float(np.percentile(refused, 90)) if refused.size else float("nan")
        print(
            f"{label:20s} {len(cases):4d} {len(rows['reached']):8d} {med(rows['reached'])} "
            f"{len(rows['proof']):7d} {med(rows['proof'])} {len(rows['search']):8d} "
            f"{med(rows['search'])} {1e3 * p90:8.2f} {1e3 * ys:9.2f} {p90 / ys:14.1f}x "
            f"{len(cases) / total:9.1f}"
        )
    print(
        "times in ms per vgt.plan; refusal p90 over proved and searched refusals; yardstick: "
        "the SLSQP rod problem timed in this process between the group's plans (median)"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer cases, no n=80 reference")
    ap.add_argument("--no-ipopt", action="store_true")
    ap.add_argument("--only", default="", help="run the groups whose label starts with this")
    args = ap.parse_args(argv)
    q = args.quick
    if args.only == "refusals":
        refusals(q)
        return 0
    try:
        import casadi  # noqa: F401

        have_ipopt = not args.no_ipopt
    except ImportError:
        have_ipopt = False
        print("casadi not installed (pip install vgt[bench]): IPOPT column skipped")
    groups = [("3-6 mixed", lambda: mixed_cases(10 if q else 30), True)]
    for n, k in ((5, 10), (10, 8), (20, 6), (40, 4), (80, 2), (160, 2)):
        if q and n > 80:
            continue
        count = max(2, k // 2) if q else k
        groups.append((f"n={n} 3 spheres", lambda n=n, c=count: sphere_cases(n, c), n <= 40))
    groups.append(("caged", lambda: hard_cases("d", 3 if q else 6, "caged"), True))
    groups.append(("narrow", lambda: hard_cases("a", 10 if q else 30), True))
    groups.append(("curled 15-21", lambda: curled_cases(6 if q else 20), True))
    # warm-up (imports, kernel compilation or cache loading, first QP solver loads)
    # outside the timings; warm_up also compiles the long chains' lifted QP path
    warm_up()
    for scene, target, _ in mixed_cases(3):
        vgt.plan(scene, target)
        _plan_slsqp(scene, target)
    for scene, target, _ in hard_cases("d", 1, "caged"):
        vgt.plan(scene, target)
    from benchmarks.yardstick import yardstick

    yard_before = 1e3 * yardstick()
    results = []
    head = (
        f"{'case':18s} {'planner':10s} {'n':>3s} {'success':>8s} {'median':>9s} {'p90':>9s} "
        f"{'iters':>6s} {'ms/iter':>8s} {'false':>5s} {'fallbk':>6s} {'direct':>6s} {'ratio':>7s}"
        f" {'x yard':>7s}"
    )
    print(head)
    print("-" * len(head))
    for label, make, with_ref in groups:
        if not label.startswith(args.only):
            continue
        cases = make()
        planners = ["auto"]
        n_mod = int(label.split()[0][2:]) if label.startswith("n=") else 0
        if with_ref or (not q and n_mod <= 80):
            planners.append("reference")
        if n_mod >= structured_sqp.LIFTED_MIN_MODULES:
            planners.append("condensed")
        if have_ipopt and 0 < n_mod <= 40:
            planners.append("ipopt")
        results.append((label, run(planners, cases)))
    yard = 0.5 * (yard_before + 1e3 * yardstick())
    for label, rows in results:
        base = rows["auto"]["median"]
        for p, r in rows.items():
            ratio = "" if p == "auto" else f"{r['median'] / base:6.1f}x"
            print(
                f"{label:18s} {p:10s} {r['count']:3d} {r['rate']:8.1%} {r['median']:9.1f} "
                f"{r['p90']:9.1f} {r['iters']:6.0f} {r['per_iter']:8.2f} {r['false']:5d} "
                f"{r['fallback'] if p == 'auto' else '':>6} "
                f"{r['direct'] if p == 'auto' else '':>6} {ratio:>7s} {r['median'] / yard:6.1f}x"
            )
    for label, rows in results:
        if label.startswith("curled"):  # the planners have no rows for adjacent modules
            print(
                f"{label}: least adjacent-module clearance of auto's plans "
                f"{rows['auto']['adjacent']:.1f} (the check's, required: the clearance)"
            )
    print(f"yardstick (benchmarks/yardstick.py) {yard:.2f} ms, mean of before and after")
    if "paper".startswith(args.only) or not args.only:
        print(paper_path())
    print(
        "times in ms per plan; ratio = this planner's median / auto median; "
        "false = successes failing the truss oracle (caged: any success)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
