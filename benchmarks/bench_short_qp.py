"""Dense QP solvers on the QPs that short-chain plans solve: time per QP and accuracy.

Run ``python -m benchmarks.bench_short_qp [--count N]`` from the repository root.
The QPs are captured from :func:`vgt.plan`
on the 3-6 module mixed scenes of :func:`benchmarks.bench_physical_speed.mixed_cases`
(every call of ``vgt.kernels.sqp_terms.dense_step``), then each is solved,
in the same process, by:

- ``dual_qp``: :func:`vgt.kernels.dual_qp.solve_qp` (the planner's own, a Cython kernel);
- ``daqp``: DAQP's ``daqp.solve`` (dual active set);
- ``piqp``: PIQP's dense solver, as ``structured_sqp._piqp_step`` calls it;
- ``proxqp``: ProxQP's dense ``proxsuite.proxqp.dense.solve`` (``eps_abs`` 1e-9);
- ``clarabel``: Clarabel (interior point, sparse, default settings);

those not installed are skipped. Time: the median of 7 calls per QP (the
problem's set-up included), then the median and p90 over the QPs (us).
Accuracy: against a reference per QP, the ``dual_qp`` or DAQP solution with the
smaller KKT residual (both active-set methods; the residual relative to the
data's scale, as ``tests/test_kernels_dual_qp._kkt``): the largest and p90
``max |x - x_ref|`` and the largest relative objective difference. A solver that
does not report the QP solved counts in ``fail``.
"""

from __future__ import annotations

import argparse
import importlib.util
import time

import numpy as np

import vgt
from vgt.kernels import dual_qp, sqp_terms

from benchmarks.bench_physical_speed import mixed_cases


def capture(count: int) -> list[dict]:
    """The QPs of ``count`` mixed-scene plans, each as the solvers' arrays."""
    seen = []
    step = sqp_terms.dense_step

    def recording(*args):
        seen.append(tuple(np.array(v, copy=True) if isinstance(v, np.ndarray) else v for v in args))
        return step(*args)

    sqp_terms.dense_step = recording
    try:
        for scene, target, _ in mixed_cases(count):
            vgt.plan(scene, target)
    finally:
        sqp_terms.dense_step = step
    out = []
    for h, g, j_eq, c_eq, j_in, c_in, y, radius, penalty, _ in seen:
        c_qp = sqp_terms.qp_row_values(j_in, c_in)
        G, a, ct, b = sqp_terms.dense_qp(h, g, j_eq, c_eq, j_in, c_qp, y, radius, penalty)
        lo, hi = sqp_terms.trust_box(y, radius)
        P, q, lb, ub, A, Gm, _, _ = sqp_terms.elastic_qp(
            h, g, j_eq, c_eq, j_in, c_qp, lo, hi, penalty, False
        )
        out.append(
            {"G": G, "a": a, "ct": ct, "b": b, "meq": len(c_eq), "P": P, "q": q, "lb": lb,
             "ub": ub, "A": A, "Gm": Gm, "beq": -c_eq, "hin": c_qp}
        )  # fmt: skip
    return out


def kkt(f: dict, x, lagr) -> float:
    """The largest KKT residual of ``x``, ``lagr`` relative to the data's scale."""
    G, a, ct, b, meq = f["G"], f["a"], f["ct"], f["b"], f["meq"]
    slack = ct @ x - b
    scale = 1.0 + np.abs(a).max() + np.abs(G @ x).max()
    rel = slack / (1.0 + np.abs(b) + np.abs(ct) @ np.abs(x))
    return max(
        np.abs(G @ x - a - ct.T @ lagr).max() / scale,
        np.abs(rel[:meq]).max(initial=0.0),
        max(0.0, -rel[meq:].min(initial=0.0)),
        max(0.0, -lagr[meq:].min(initial=0.0)) / scale,
        np.abs(lagr[meq:] * rel[meq:]).max(initial=0.0) / scale,
    )


def solve_dual_qp(f):
    status, x, lagr = dual_qp.solve_qp(f["G"], f["a"], f["ct"], f["b"], f["meq"])
    return (x, lagr) if status == dual_qp.SOLVED else None


def solve_daqp(f):
    import daqp

    m, meq = len(f["b"]), f["meq"]
    sense = np.zeros(m, dtype=np.int32)
    sense[:meq] = 5  # DAQP's equality flag
    upper = np.where(np.arange(m) < meq, f["b"], 1e30)
    x, _, flag, info = daqp.solve(f["G"], -f["a"], f["ct"], upper, f["b"], sense)
    return (np.asarray(x), -np.asarray(info["lam"])) if flag == 1 else None


def solve_piqp(f):
    import piqp

    s = piqp.DenseSolver()
    s.settings.verbose = False
    s.setup(f["P"], f["q"], f["A"], f["beq"], f["Gm"], None, f["hin"], f["lb"], f["ub"])
    return (np.asarray(s.result.x), None) if s.solve() == piqp.PIQP_SOLVED else None


def solve_proxqp(f):
    from proxsuite import proxqp

    lower = np.full(len(f["hin"]), -1e30)
    r = proxqp.dense.solve(f["P"], f["q"], f["A"], f["beq"], f["Gm"], lower, f["hin"],
                           l_box=f["lb"], u_box=f["ub"], eps_abs=1e-9, eps_rel=0.0,
                           verbose=False)  # fmt: skip
    solved = r.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
    return (np.asarray(r.x), None) if solved else None


def solve_clarabel(f):
    import clarabel
    import scipy.sparse as sp

    nt = len(f["q"])
    eye = sp.identity(nt, format="csc")
    A = sp.vstack([sp.csc_matrix(f["A"]), sp.csc_matrix(f["Gm"]), eye, -eye], format="csc")
    b = np.concatenate([f["beq"], f["hin"], f["ub"], -f["lb"]])
    cones = [clarabel.NonnegativeConeT(len(f["hin"]) + 2 * nt)]
    if len(f["beq"]):
        cones.insert(0, clarabel.ZeroConeT(len(f["beq"])))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    P = sp.triu(sp.csc_matrix(f["P"]), format="csc")
    sol = clarabel.DefaultSolver(P, f["q"], A, b, cones, settings).solve()
    return (np.asarray(sol.x), None) if str(sol.status) == "Solved" else None


SOLVERS = {
    "dual_qp": (solve_dual_qp, "Cython"),
    "daqp": (solve_daqp, "daqp"),
    "piqp": (solve_piqp, "piqp"),
    "proxqp": (solve_proxqp, "proxsuite"),
    "clarabel": (solve_clarabel, "clarabel"),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=30, help="mixed scenes planned (default 30)")
    args = ap.parse_args(argv)
    qps = capture(args.count)
    solvers = {k: fn for k, (fn, mod) in SOLVERS.items() if importlib.util.find_spec(mod)}
    for fn in solvers.values():  # warm-up: imports, first calls
        fn(qps[0])
    rec = {k: {"t": [], "dx": [], "df": [], "fail": 0} for k in solvers}
    for f in qps:
        refs = [r for r in (solve_dual_qp(f), solve_daqp(f)) if r is not None]
        ref = min(refs, key=lambda r: kkt(f, *r))[0]

        def obj(x, f=f):
            return 0.5 * x @ f["P"] @ x + f["q"] @ x

        for name, fn in solvers.items():
            times = []
            for _ in range(7):
                t0 = time.perf_counter()
                got = fn(f)
                times.append(time.perf_counter() - t0)
            r = rec[name]
            r["t"].append(1e6 * float(np.median(times)))
            if got is None or not np.isfinite(got[0]).all():
                r["fail"] += 1
                continue
            r["dx"].append(np.abs(got[0] - ref).max())
            r["df"].append(abs(obj(got[0]) - obj(ref)) / max(1.0, abs(obj(ref))))
    sizes = sorted({len(f["a"]) for f in qps})
    print(f"{len(qps)} QPs of {args.count} mixed-scene plans; variables {sizes}")
    print(f"{'solver':10s} {'median us':>10s} {'p90 us':>9s} {'fail':>5s} {'max dx':>9s} "
          f"{'p90 dx':>9s} {'max rel obj':>12s}")  # fmt: skip
    for name, r in rec.items():
        dx = np.array(r["dx"] or [np.nan])
        df = np.array(r["df"] or [np.nan])
        print(
            f"{name:10s} {np.median(r['t']):10.1f} {np.percentile(r['t'], 90):9.1f} "
            f"{r['fail']:5d} {dx.max():9.1e} {np.percentile(dx, 90):9.1e} {df.max():12.1e}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
