r"""Detours for a motion that does not stop: a compiled search, certified edge by edge.

A motion that never stops cruises along its path, so its duration is about
the path's length in the max-norm of actuator space divided by the velocity
limit. The detour is a polyline ``start, w_1, ..., w_K, goal`` found by the
compiled search of ``vgt.kernels.detour`` (``vgt.kernels.detour.Checker.plan``):

1. **RRT-Connect** in the box of strokes (seeded: deterministic for a seed),
   every tree edge certified by the continuous check of
   :func:`vgt.motion.clearance.certify_segment` (the same bound, compiled),
   its margins taken less a small buffer so that the C2 curve fitted later
   has room;
2. **shortcuts** between random points of the path and **partial shortcuts**
   (one actuator or one module made linear along a stretch), kept when the
   max-norm length drops and the new edges are certified, then **vertex
   removal**;
3. **pulls**: each vertex moves towards the closest point that adds nothing
   to the max-norm length of its two edges, by halving steps, each move kept
   only with both new edges certified.

Every edge of the result is then certified again with no buffer and the
defaults of :func:`~vgt.motion.clearance.certify_segment` (the compiled
certificate gives its breakpoints, margins and speeds); a polyline with an
edge that fails is not a result. Up to ``tries`` seeds are searched, until
``enough`` of them find a detour.

4. **Waypoint optimisation** (:func:`optimise_waypoints`), when the shortest
   detour's max-norm length is over ``good_enough`` times the straight
   move's: a few rounds of a small SQP on DAQP from it (not from many
   starts) minimise the max-norm length under the margins sampled along the
   edges (exact Jacobians from the compiled chain model, all samples in one
   kernel call); each round's answer is a step,
   taken as far as every new edge is certified without a buffer.

The candidates (the optimised polyline first, then the seeds' detours,
shortest first) are scored with ``score`` (the smooth planner's duration of
the fitted, timed curve) until one scores finite; if its score is over
``accept``, the next is scored too and the better kept. In the usual case
only the chosen polyline is fitted and timed.
"""

from __future__ import annotations

import contextlib
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

import daqp
import numpy as np
import scipy.optimize

from ..distance import pack_obstacles
from ..errors import AssemblyError, InputError
from ..kernels import detour as kdetour
from ..kernels.distance import PARAM_SIZE
from ..planning.physical.chain_model import obstacle_bounding_spheres
from ..planning.physical.compiled_model import CompiledChainModel as ChainModel
from ..planning.physical.compiled_model import chain_model
from ..scene import Scene
from ..truss import member_table
from .clearance import SegmentCertificate, certify_segment, clearance
from .margin_jacobian import capped_margins
from .path import PathResult

__all__ = [
    "KERNEL_STAGES",
    "OptimisedWaypoints",
    "compiled_checker",
    "edge_certificate",
    "find_detour",
    "optimise_waypoints",
]

#: The stages of the compiled search whose wall times :func:`find_detour` reports.
KERNEL_STAGES = ("rrt", "shortcut", "pull")

_MU = 1e-3  # the waypoint optimisation's weight of the squared edge lengths (spreads the waypoints)


def compiled_checker(scene: Scene) -> kdetour.Checker:
    """The compiled margins, edge certificates and search of ``scene`` (``vgt.kernels.detour``).

    Raises
    ------
    InputError
        An obstacle without a compiled distance (only Sphere, Capsule, Box have one).
    """
    obstacles = tuple(scene.obstacles)
    packed = pack_obstacles(obstacles)
    if packed is None:
        j = next(j for j, ob in enumerate(obstacles) if pack_obstacles([ob]) is None)
        raise InputError(
            f"scene.obstacles[{j}]", type(obstacles[j]).__name__,
            "the compiled detour search has distances for Sphere, Capsule and Box only",
        )  # fmt: skip
    kinds, params = packed
    centre, radius = obstacle_bounding_spheres(obstacles)
    if not obstacles:
        kinds, params = np.empty(0, dtype=np.int64), np.empty((0, PARAM_SIZE))
    geom, plan = scene.module, scene.planner
    table = member_table(scene.n_modules, geom.joint_offset > 0)
    lo, hi = geom.stroke
    return kdetour.Checker(
        geom.packed, scene.n_modules, np.ascontiguousarray(table.ends, dtype=np.int64),
        np.ascontiguousarray(table.module, dtype=np.int64), kinds, params,
        np.ascontiguousarray(centre, dtype=float), np.ascontiguousarray(radius, dtype=float),
        float(plan.member_radius), float(plan.clearance), float(plan.required_self_clearance),
        float(lo), float(hi),
    )  # fmt: skip


def edge_certificate(
    checker: kdetour.Checker, qa, qb, *, safety: float = 1.5, **options
) -> SegmentCertificate:
    """The continuous check of the straight move ``qa -> qb`` by the compiled certificate.

    The bound and the breakpoints of :func:`~vgt.motion.clearance.certify_segment`
    (its options: ``safety``, ``speed_ratio``, ``initial``, ``min_step``,
    ``max_evaluations``). A certified edge gets every breakpoint; one that is
    not gets those visited up to the first interval that failed.
    """
    qa = np.ascontiguousarray(qa, dtype=float)
    qb = np.ascontiguousarray(qb, dtype=float)
    code, s, m, lb, v, evals = checker.certify(qa, qb, 0.0, safety, **options)
    ok = code == kdetour.CERTIFIED
    return SegmentCertificate(ok, kdetour.REASONS[code], s, m, lb, v, safety, int(evals))


def find_detour(
    scene: Scene,
    start,
    goal,
    *,
    seed: int = 0,
    tries: int = 3,
    enough: int = 2,
    step: float | None = None,
    factors=(np.inf,),
    max_nodes: int = 1000,
    shortcuts: int | None = None,
    partials: int | None = None,
    sweeps: int = 4,
    screen: float = 0.3,
    buffer: float | None = None,
    score: Callable[[np.ndarray], float] | None = None,
    good_enough: float = 1.05,
    accept: float = np.inf,
    per_length: float = 0.0,
    polish: int = 10,
    solver: str = "daqp",
    lazy: bool = True,
    stage=None,
) -> PathResult:
    """A certified polyline ``start -> goal``: the straight move if it is clear, else a detour.

    Parameters
    ----------
    scene : Scene
    start, goal : array, shape (n, 3)
        Clear, in-stroke actuator lengths (length unit).
    seed : int
        Seed of the first search; later tries take ``seed + 1``, ...
    tries : int
        Largest number of searches (each with its own seed).
    enough : int
        The searches stop once this many detours are found (a search may
        find none). On the ten chain detours of ``benchmarks/bench_motion.py``
        a third seed's detour never won over the first two.
    step : float, optional
        Largest RRT-Connect edge, Euclidean in actuator space (length unit);
        default a quarter of the stroke.
    factors : sequence of float
        The search's cones (``vgt.kernels.detour.Checker.plan``): the
        detour's max-norm length is first sought within the first times the
        straight move's, ...; ``inf`` for no bound.
    max_nodes : int
        Nodes of both trees together before a search gives up a cone.
    shortcuts : int, optional
        Random shortcut tries per search; default 30 when ``polish`` is 0,
        else none: the waypoint optimisation shortens the polyline better
        (on the ten chain detours of ``benchmarks/bench_motion.py`` the same
        durations, and a third less planning time, without them).
    partials : int, optional
        Random partial shortcut tries per search (one actuator or module);
        default 20 when ``polish`` is 0, else none.
    sweeps : int
        Largest number of pull sweeps per search.
    screen : float
        The search's margins are capped at ``screen * batten`` (the same
        certificate on a lower bound; pairs farther are not measured).
    buffer : float, optional
        Margin kept by the search's edges (length unit); default
        ``0.01 * batten``, at most half the start's and the goal's clearance margins.
    score : callable, optional
        ``score(waypoints) -> float`` of a certified detour (smaller is better;
        ``inf`` rejects one); default its max-norm length. The detours of
        the ``tries`` seeds are scored shortest (max-norm) first, until one
        scores finite.
    good_enough : float
        When the shortest detour's max-norm length is over ``good_enough``
        times the straight move's, the waypoint optimisation runs from it
        before any scoring; otherwise it runs from the best scored detour
        when that scores over ``accept`` (then two polylines are timed).
    accept : float
        A score at which the first candidate that scores is taken; over it,
        the next candidate is scored too and the better of the two kept.
    per_length : float
        A lower bound of a polyline's score per unit of its max-norm length
        (``1 / max_velocity`` for a duration, s per length unit): a candidate
        whose bound is no better than the best score is not scored.
    polish : int
        Iterations per round of the waypoint optimisation
        (:func:`optimise_waypoints`; 0: none); its certified polyline, when
        shorter, is scored first.
    solver : {"daqp", "slsqp"}
        The waypoint optimisation's solver (:func:`optimise_waypoints`).
    lazy : bool
        With a ``score``: the first seed is searched alone, its detour
        optimised when over ``good_enough`` and scored; when that scores
        within ``accept`` it is the result (one search); otherwise the other
        seeds are searched and every candidate competes as above.
    stage : callable, optional
        ``stage(name)`` returns a context manager that times a stage; the
        edge certificates are timed as ``"certify"``, the waypoint
        optimisation (with its own certificates) as ``"polish"``.

    Returns
    -------
    PathResult
        ``method`` is ``"straight"`` or ``"waypoints"`` on success;
        ``attempts`` the number of searches; ``stage_times_s`` the kernel's
        wall time in each of :data:`KERNEL_STAGES` (s).
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    timed = stage if stage is not None else (lambda name: contextlib.nullcontext())
    straight = np.stack([start, goal])
    checker, cert = _straight_move(scene, start, goal, timed)
    if cert.certified:
        return PathResult(straight, [cert], True, "straight", "the straight move is clear")
    geom, polish = scene.module, int(polish)
    buffer, step, shortcuts, partials = _search_settings(
        scene, start, goal, buffer, step, shortcuts, partials, polish
    )
    history, attempts = [f"straight move: {cert.reason}"], 0
    seconds = dict.fromkeys(KERNEL_STAGES, 0.0)
    found = []  # (max-norm length, seed, waypoints, certificates)

    def search(k: int) -> None:
        """Seed ``seed + k``'s detour, certified without the buffer, into ``found``."""
        nonlocal attempts
        attempts += 1
        status, wp, info = checker.plan(
            np.ascontiguousarray(start), np.ascontiguousarray(goal), int(seed) + k,
            step=step, factors=tuple(float(f) for f in factors), max_nodes=int(max_nodes),
            buffer=max(float(buffer), 0.0), shortcuts=shortcuts, partials=partials,
            sweeps=int(sweeps), cap=float(screen) * geom.batten,
        )  # fmt: skip
        for name in KERNEL_STAGES:
            seconds[name] += info[f"{name}_s"]
        if status != kdetour.PLAN_FOUND:
            why = "an end has less margin than the buffer" if status == kdetour.PLAN_BAD_END else (
                f"RRT-Connect met no connection in {info['nodes']} nodes")  # fmt: skip
            history.append(f"seed {int(seed) + k}: {why}")
            return
        with timed("certify"):
            certs = [edge_certificate(checker, a, b) for a, b in itertools.pairwise(wp)]
        if not all(c.certified for c in certs):
            history.append(f"seed {int(seed) + k}: an edge fails the check without the buffer")
            return
        length = _max_norm_length(wp)
        history.append(
            f"seed {int(seed) + k}: {len(wp) - 2} waypoint(s) from {info['rrt_vertices']} "
            f"(RRT-Connect, {info['nodes']} nodes, {info['edges']} edge checks), max-norm "
            f"length {length:.4g}"
        )
        found.append((length, int(seed) + k, wp, certs))

    reach = float(np.abs(goal - start).max())

    def optimised(length, k, wp):
        """The waypoint optimisation's certified polyline from ``wp``, or None if unchanged."""
        with timed("polish"):
            opt = optimise_waypoints(
                scene, checker, wp, max(float(buffer), 0.0), maxiter=polish, solver=solver
            )
        history.extend(opt.history)
        return (opt.length, k, opt.waypoints, opt.certificates) if opt.certificates else None

    search(0)
    done = None  # the seed detour the lazy first step already optimised (or scored)
    if lazy and found and score is not None and int(tries) > 1:
        # the first seed alone: its detour (optimised when long) taken if it scores within
        # ``accept``; otherwise the other seeds are searched and every candidate competes
        done = cand = found[0]
        if polish > 0 and cand[0] > good_enough * reach:
            better = optimised(*cand[:3])
            if better is not None:
                cand = better
        value = float(score(cand[2]))
        history.append(f"seed {cand[1]} first: max-norm length {cand[0]:.4g}, score {value:.4g}")
        if value <= accept:
            return _found(cand[2], cand[3], value, attempts, history, seconds)
    for k in range(1, max(1, int(tries))):
        if len(found) >= max(int(enough), 1):
            break
        search(k)
    seeds = sorted(found, key=lambda f: (f[0], f[1]))  # the searches' own detours
    found = list(seeds) if done is None or cand is done else [cand, *seeds]
    # the waypoint optimisation from the shortest seed detour, when it is longer than
    # ``good_enough`` straight moves (and not optimised already); the candidates are then
    # scored (``score``: a fit and a timing each) shortest first until one scores finite
    tried = polish <= 0 or not seeds or seeds[0] is done
    if not tried and seeds[0][0] > good_enough * reach:
        tried, better = True, optimised(*seeds[0][:3])
        if better is not None:
            found.append(better)
    found.sort(key=lambda f: (f[0], f[1]))
    best = _pick(found, score, per_length, accept, history)
    if best is not None and best[0] > accept and not tried:  # short, but slow: optimise it
        k = next(f[1] for f in found if f[2] is best[1])
        better = optimised(_max_norm_length(best[1]), k, best[1])
        value = np.inf if better is None else float(score(better[2])) if score else better[0]
        history.append(f"optimised: score {value:.4g}")
        if better is not None and value < best[0]:
            best = (value, better[2], better[3])
    if best is None:
        with timed("certify"):
            cert = certify_segment(scene, start, goal)  # every breakpoint of the failure
        msg = f"no clear detour found: {attempts} compiled searches (RRT-Connect, shortcuts)"
        return PathResult(straight, [cert], False, "none", msg, attempts, history, seconds)
    value, wp, certs = best
    return _found(wp, certs, value, attempts, history, seconds)


def _search_settings(scene: Scene, start, goal, buffer, step, shortcuts, partials, polish: int):
    """:func:`find_detour`'s ``(buffer, step, shortcuts, partials)``, defaults filled in.

    The buffer: ``0.01`` batten, at most half the ends' clearance margins; the
    step: a quarter of the stroke; the random (partial) shortcuts: 30 (20)
    without the waypoint optimisation, none with it.
    """
    if buffer is None:
        m_ends = float(min(clearance(scene, start), clearance(scene, goal)))
        buffer = min(0.01 * scene.module.batten, 0.5 * (m_ends - scene.planner.clearance))
    lo, hi = scene.module.stroke
    step = 0.25 * (hi - lo) if step is None else float(step)
    shortcuts = (30 if polish <= 0 else 0) if shortcuts is None else int(shortcuts)
    partials = (20 if polish <= 0 else 0) if partials is None else int(partials)
    return buffer, step, shortcuts, partials


def _straight_move(scene: Scene, start: np.ndarray, goal: np.ndarray, timed):
    """``(compiled checker, certificate of the straight move start -> goal)``.

    Raises the checker's :class:`InputError` (an obstacle without a compiled
    distance) unless the straight move is clear, when the checker is None.
    """
    try:
        checker = compiled_checker(scene)
    except InputError:  # an obstacle without a compiled distance: only the straight move
        with timed("certify"):
            cert = certify_segment(scene, start, goal)
        if cert.certified:
            return None, cert
        raise
    with timed("certify"):
        return checker, edge_certificate(checker, start, goal)


def _found(wp, certs, value: float, attempts: int, history, seconds) -> PathResult:
    """The successful :class:`PathResult` of the certified detour ``wp`` that scored ``value``."""
    searches = "search" if attempts == 1 else "searches"
    msg = (
        f"the straight move collides; a detour over {len(wp) - 2} waypoint(s) (score "
        f"{value:.4g}) passes the continuous check ({attempts} compiled {searches})"
    )
    return PathResult(wp, certs, True, "waypoints", msg, attempts, history, seconds)


def _pick(found, score, per_length: float, accept: float, history) -> tuple | None:
    """The best ``(score, waypoints, certificates)`` of the candidates ``found``, or None.

    ``found`` holds ``(max-norm length, seed, waypoints, certificates)``,
    shortest first; each is scored (:func:`find_detour`'s ``score``, default
    its length) until one scores within ``accept`` or two have scored, and a
    candidate whose bound (``length * per_length``) cannot beat the best ends
    the scan (the rest are longer still).
    """
    best, scored = None, 0
    for length, k, wp, certs in found:
        if best is not None and length * per_length >= best[0]:
            history.append(f"seed {k}: max-norm length {length:.4g}, no faster (its bound)")
            break
        value = length if score is None else float(score(wp))
        history.append(f"seed {k}: max-norm length {length:.4g}, score {value:.4g}")
        if not np.isfinite(value):
            continue
        scored += 1
        if best is None or value < best[0]:
            best = (value, wp, certs)
        if best[0] <= accept or scored >= 2:
            break
    return best


@dataclass
class _Problem:
    """The optimisation for ``k`` waypoints, in normalised coordinates."""

    scene: Scene
    z0: np.ndarray
    z1: np.ndarray
    k: int
    samples: int
    buffer: float
    mid: float
    half: float
    screen: float = np.inf
    model: ChainModel | None = field(default=None, repr=False)
    smooth: float = 0.0
    _last: tuple = field(default=(None, None), repr=False)  # (x bytes, margins there)

    def __post_init__(self) -> None:
        if self.model is None:
            self.model = chain_model(self.scene)

    @property
    def dim(self) -> int:
        return self.z0.size

    def split(self, x):
        z = x[: self.k * self.dim].reshape(self.k, *self.z0.shape)
        return np.concatenate([self.z0[None], z, self.z1[None]]), x[self.k * self.dim :]

    def _terms(self, p) -> float:
        """The objective less its edge lengths: ``mu |d|^2 + smooth |c|^2`` of points ``p``."""
        d = np.diff(p, axis=0).reshape(self.k + 1, -1)
        c = np.diff(d, axis=0)
        return float(_MU * (d * d).sum() + self.smooth * (c * c).sum())

    def objective(self, x):
        p, r = self.split(x)
        return float(r.sum()) + self._terms(p)

    def cost(self, p) -> float:
        """The objective at points ``p`` (normalised, with the ends), ``r`` their max-norms."""
        return float(np.abs(np.diff(p, axis=0)).reshape(self.k + 1, -1).max(axis=1).sum()) + (
            self._terms(p)
        )

    def objective_grad(self, x):
        p, _ = self.split(x)
        d = np.diff(p, axis=0).reshape(self.k + 1, -1)
        gz = 2 * _MU * (d[:-1] - d[1:])
        c = np.diff(d, axis=0)  # c_i = p_{i+2} - 2 p_{i+1} + p_i, i = 0..k-1
        gp = np.zeros((self.k + 2, c.shape[1]))
        gp[2:] += c
        gp[1:-1] -= 2 * c
        gp[:-2] += c
        gz = gz + 2 * self.smooth * gp[1:-1]
        return np.concatenate([gz.ravel(), np.ones(self.k + 1)])

    def linear(self):
        """``A x >= 0`` rows for ``r_i -+ (z_{i+1} - z_i)_j``."""
        k, dim = self.k, self.dim
        diff = np.zeros(((k + 1) * dim, k * dim))
        for i in range(k + 1):
            rows = slice(i * dim, (i + 1) * dim)
            if i < k:
                diff[rows, i * dim : (i + 1) * dim] += np.eye(dim)
            if i > 0:
                diff[rows, (i - 1) * dim : i * dim] -= np.eye(dim)
        rsel = np.kron(np.eye(k + 1), np.ones((dim, 1)))
        return np.block([[-diff, rsel], [diff, rsel]])

    def linear_offset(self):
        """Constant part of the linear rows: the fixed ends enter edges 0 and K."""
        k, dim = self.k, self.dim
        off = np.zeros((k + 1) * dim)
        off[:dim] -= -self.z0.ravel()  # edge 0: z_1 - z0
        off[k * dim :] += -self.z1.ravel()  # edge K: z1 - z_K
        return np.concatenate([off, -off])

    def sample_weights(self) -> list[tuple[int, float]]:
        """``(edge, t)`` of every constrained sample: ``samples`` per edge, then the waypoints."""
        ts = np.arange(1, self.samples + 1) / (self.samples + 1)
        return [(i, t) for i in range(self.k + 1) for t in ts] + [(i, 1.0) for i in range(self.k)]

    def margins(self, x, with_grad: bool):
        """Capped margins less the buffer at the samples, and their Jacobian if asked.

        Per sample and obstacle ``min(m_o, screen) - buffer``
        (:func:`~vgt.motion.margin_jacobian.capped_margins`): the same feasible
        set as ``m_o >= buffer`` (the screen is larger than the buffer).
        """
        key = x.tobytes()
        if self._last[0] == key and (self._last[1][1] is not None or not with_grad):
            return self._last[1]  # SLSQP asks for the values and the Jacobian at one point
        p, _ = self.split(x)
        ends = self.sample_weights()
        edge = np.array([i for i, _ in ends])
        w = np.array([t for _, t in ends])[:, None, None]
        q = self.mid + self.half * ((1 - w) * p[edge] + w * p[edge + 1])
        n_obs = len(self.scene.obstacles)
        m, g = capped_margins(self.model, q, self.scene.planner.clearance, self.screen, with_grad)
        values = (m - self.buffer).ravel()
        out: tuple[np.ndarray, np.ndarray | None] = (values, None)
        if g is not None:
            # each sample moves with its edge's two ends (weights 1 - t and t), if waypoints
            jz = np.zeros((len(ends), n_obs, self.k + 2, self.dim))
            rows = np.arange(len(ends))
            w = w[:, 0, 0]
            jz[rows, :, edge] += ((1 - w) * self.half)[:, None, None] * g
            jz[rows, :, edge + 1] += (w * self.half)[:, None, None] * g
            free = jz[:, :, 1:-1].reshape(len(ends), n_obs, -1)  # the waypoints', then no r
            jac = np.concatenate([free, np.zeros((len(ends), n_obs, self.k + 1))], axis=2)
            out = (values, jac.reshape(-1, jac.shape[-1]))
        self._last = (key, out)
        return out


def _solve(prob: _Problem, guess: np.ndarray, maxiter: int):
    """One SLSQP run from ``guess`` (normalised waypoints, (K, n, 3)).

    Returns ``(z, feasible, converged)``: the waypoints (normalised, with the
    ends; None when a trial point does not assemble), whether every sampled
    margin holds, and SLSQP's own success.
    """
    eps = 1e-3
    d0 = np.diff(np.concatenate([prob.z0[None], guess, prob.z1[None]]), axis=0)
    r0 = np.abs(d0).reshape(prob.k + 1, -1).max(axis=1)
    x0 = np.concatenate([guess.ravel(), r0])
    a, off = prob.linear(), prob.linear_offset()

    def cons(x):
        return prob.margins(x, False)[0]

    def cons_jac(x):
        return prob.margins(x, True)[1]

    bounds = [(-1 + eps, 1 - eps)] * (prob.k * prob.dim) + [(0.0, 2.0)] * (prob.k + 1)
    try:
        res = scipy.optimize.minimize(
            prob.objective, x0, jac=prob.objective_grad, method="SLSQP", bounds=bounds,
            constraints=[
                {"type": "ineq", "fun": lambda x: a @ x + off, "jac": lambda x: a},
                {"type": "ineq", "fun": cons, "jac": cons_jac},
            ],
            options={"maxiter": maxiter, "ftol": 1e-9},
        )  # fmt: skip
        x = np.clip(res.x, [b[0] for b in bounds], [b[1] for b in bounds])
        feasible = bool(cons(x).min() >= -1e-9)
    except (ValueError, AssemblyError):  # a trial point that does not assemble
        return None, False, False
    return prob.split(x)[0], feasible, bool(res.success)


def _quadratic_hessian(prob: _Problem) -> np.ndarray:
    """The objective's Hessian in the waypoints (constant: ``mu |d|^2 + s |c|^2`` of them)."""
    k = prob.k
    free = np.eye(k + 2)[:, 1:-1]  # the points from the waypoints (the ends are fixed)
    d = np.diff(free, axis=0)  # edges, (k + 1, k)
    c = np.diff(d, axis=0)  # turns, (k, k)
    return np.kron(2 * _MU * d.T @ d + 2 * prob.smooth * c.T @ c, np.eye(prob.dim))


def _solve_daqp(prob: _Problem, guess: np.ndarray, maxiter: int, trust: float = 0.25):
    """A small SQP from ``guess`` (normalised waypoints, (K, n, 3)) on DAQP, as :func:`_solve`.

    Each iteration a QP in the steps of the waypoints and the edges' max-norms
    ``r``: the objective's exact model (linear in ``r``, quadratic in the
    waypoints: :func:`_quadratic_hessian`; ``r`` a small proximal weight), the
    linear rows of ``r`` exactly, the sampled margins below their cap
    linearised, the stroke's bounds and a trust box of ``trust`` (normalised)
    on the waypoints' steps. A step is accepted when it lowers the merit
    ``objective + worst violation / (10 buffer)`` (a step may leave a sampled
    margin short; the next QP's rows correct it); otherwise the box is halved.
    It stops after ``maxiter`` QPs, at a step under 1e-6 (converged), or when
    the box falls under 1e-4. An answer short of half the buffer at a sample
    gives way to the last iterate that kept them all (the edges are certified
    after, in any case).
    """
    eps = 1e-3
    d0 = np.diff(np.concatenate([prob.z0[None], guess, prob.z1[None]]), axis=0)
    x = np.concatenate([guess.ravel(), np.abs(d0).reshape(prob.k + 1, -1).max(axis=1)])
    nz = prob.k * prob.dim
    a, off = prob.linear(), prob.linear_offset()
    hess = np.zeros((x.size, x.size))
    hess[:nz, :nz] = _quadratic_hessian(prob)
    hess[nz:, nz:] = 1e-6 * np.eye(prob.k + 1)  # r enters linearly: a proximal weight
    hess[:nz, :nz] += 1e-8 * np.eye(nz)
    lower = np.concatenate([np.full(nz, -1 + eps), np.zeros(prob.k + 1)])
    upper = np.concatenate([np.full(nz, 1 - eps), np.full(prob.k + 1, 2.0)])
    try:
        m, jac = prob.margins(x, True)
    except AssemblyError:
        return None, False, False
    viol, value, converged = max(0.0, -float(m.min())), prob.objective(x), False
    weight = 1.0 / (10.0 * max(prob.buffer, 1e-6))  # the merit's price of a violation
    feasible_x = x if viol <= 1e-9 else None
    for _ in range(max(int(maxiter), 0)):
        live = np.flatnonzero(np.any(jac != 0.0, axis=1))  # rows at the cap have no gradient
        rows = np.concatenate([a, jac[live]])
        box = np.concatenate([np.full(nz, trust), np.full(prob.k + 1, np.inf)])
        lo = np.maximum(lower - x, -box)
        hi = np.minimum(upper - x, box)
        r_lo = np.concatenate([-(a @ x + off), -m[live]])
        dx, _, flag, _ = daqp.solve(
            hess, prob.objective_grad(x), rows, np.concatenate([hi, np.full(len(rows), 1e30)]),
            np.concatenate([lo, r_lo]),
        )  # fmt: skip
        if flag < 1:  # no step within the box keeps the linearised rows
            trust *= 0.5
            if trust < 1e-4:
                break
            continue
        dx = np.asarray(dx)
        trial = x + dx
        try:
            m_t, jac_t = prob.margins(trial, True)
        except AssemblyError:
            trust *= 0.5
            continue
        viol_t, value_t = max(0.0, -float(m_t.min())), prob.objective(trial)
        if value_t + weight * viol_t < value + weight * viol:  # the L-inf merit drops
            x, m, jac, viol, value = trial, m_t, jac_t, viol_t, value_t
            if viol <= 1e-9:
                feasible_x = x
            if np.abs(dx[:nz]).max() < 1e-6:
                converged = True
                break
            if np.abs(dx[:nz]).max() >= 0.99 * trust:
                trust = min(2 * trust, 0.5)
        else:
            trust *= 0.5
            if trust < 1e-4:
                converged = viol <= 1e-9
                break
    if viol > 0.5 * prob.buffer and feasible_x is not None:
        x, viol = feasible_x, 0.0  # the last iterate that kept every sampled margin
    x = np.clip(x, lower, upper)
    return prob.split(x)[0], viol <= 1e-9, converged


#: The waypoint optimisation's round solvers (``optimise_waypoints(solver=...)``).
_SOLVERS = {"daqp": _solve_daqp, "slsqp": _solve}


def _max_norm_length(waypoints: np.ndarray) -> float:
    """The polyline's length in the max-norm of actuator space (length unit)."""
    steps = np.abs(np.diff(waypoints, axis=0)).reshape(len(waypoints) - 1, -1)
    return float(steps.max(axis=1).sum())


@dataclass
class OptimisedWaypoints:
    """The result of :func:`optimise_waypoints`.

    Attributes
    ----------
    waypoints : array, shape (K + 2, n, 3)
        The certified polyline (the given one when nothing better was certified).
    certificates : list of SegmentCertificate, length K + 1
        Every edge's certificate without a buffer (empty for the given polyline).
    length : float
        Its max-norm length (length unit).
    rounds : int
        Solver runs made.
    history : list of str
        What each round gave.
    """

    waypoints: np.ndarray
    certificates: list[SegmentCertificate]
    length: float
    rounds: int
    history: list[str]


def optimise_waypoints(
    scene: Scene,
    checker: kdetour.Checker,
    waypoints,
    buffer: float,
    *,
    maxiter: int = 10,
    rounds: int = 2,
    samples: int = 8,
    smooth: float = 0.3,
    densify: bool = True,
    screen: float = 0.3,
    steps=(1.0, 0.5),
    solver: str = "daqp",
) -> OptimisedWaypoints:
    r"""The waypoints of a certified polyline moved to a shorter, smoother one, edges certified.

    Each round runs ``solver`` (``maxiter`` iterations: DAQP's SQP by default) on

    .. math::
        \min \sum_i r_i + \mu \sum_i \|d_i\|^2 + s \sum_i \|d_{i+1} - d_i\|^2, \quad
        -r_i \le (d_i)_j \le r_i, \quad m_o(q_s) \ge b,

    ``d_i = z_{i+1} - z_i``, in stroke-normalised coordinates ``z`` (``|z| <=
    1``: the stroke): the max-norm length (the cruise time), a small spread
    ``mu`` and ``s = smooth`` on the turns (a motion that never stops slows
    down at each corner); the margins ``m_o`` capped at ``screen`` battens with
    exact Jacobians from the compiled chain model, at ``samples`` points of
    every edge and at the waypoints, ``b = buffer``. It starts from the given
    polyline (with ``densify``, each edge split at its midpoint first: the
    same certified segments, more freedom to turn), not from many starts. Its
    answer ``w*`` is a step: the polyline ``w + t (w* - w)`` is taken for the
    first ``t`` of ``steps`` that lowers that objective with every edge
    certified by the compiled continuous check with no buffer (the defaults
    of :func:`~vgt.motion.clearance.certify_segment`). A round whose full
    step fails doubles the samples of the next; the rounds stop when a full
    step of a converged run is taken, when the solver's answer is no lower,
    when the objective drops by under 0.1 % or the length reaches the
    straight move's (no polyline is shorter), or after ``rounds``.

    Parameters
    ----------
    scene : Scene
    checker : vgt.kernels.detour.Checker
        The scene's (:func:`compiled_checker`).
    waypoints : array, shape (K + 2, n, 3)
        A polyline whose edges are certified (length unit).
    buffer : float
        Margin kept at the samples (length unit, >= 0).
    maxiter : int
        Iterations (QPs) per round.
    rounds : int
        Largest number of solver runs.
    samples : int
        Sampled points per edge in the first round.
    smooth : float
        ``s``, the weight of the turns (>= 0).
    densify : bool
        Split every edge at its midpoint before the first round.
    screen : float
        The margins are capped at ``screen * batten`` (> the buffer: the same
        feasible set; pairs farther are not measured).
    steps : sequence of float
        The step fractions tried in turn, in (0, 1].
    solver : {"daqp", "slsqp"}
        Each round's optimiser: a small SQP whose QPs DAQP solves
        (:func:`_solve_daqp`: the objective's exact quadratic model, the
        sampled margins below the cap linearised, a trust box; ``maxiter`` QPs),
        or scipy's SLSQP (``maxiter`` iterations).

    Returns
    -------
    OptimisedWaypoints
        The given polyline, no certificates, when no step was taken.
    """
    given = np.array(waypoints, dtype=float)
    if given.ndim != 3 or len(given) < 3:
        raise InputError("waypoints", np.shape(waypoints), "expected shape (K + 2, n, 3), K >= 1")
    if not (np.isfinite(smooth) and smooth >= 0):
        raise InputError("smooth", smooth, "must be a finite number >= 0")
    if solver not in _SOLVERS:
        raise InputError("solver", solver, f"expected one of {sorted(_SOLVERS)}")
    wp = given
    if densify:
        wp = np.empty((2 * len(given) - 1, *given.shape[1:]))
        wp[0::2], wp[1::2] = given, 0.5 * (given[:-1] + given[1:])
    lo, hi = scene.module.stroke
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    k = len(wp) - 2
    history, runs = [], 0
    bound = float(np.abs(wp[-1] - wp[0]).max())  # no polyline is shorter (the triangle inequality)
    certs: list[SegmentCertificate] = []
    model = chain_model(scene)
    z0, z1 = (wp[0] - mid) / half, (wp[-1] - mid) / half
    cost = _Problem(scene, z0, z1, k, samples, buffer, mid, half, model=model, smooth=smooth).cost
    value = cost((wp - mid) / half)
    for _ in range(max(int(rounds), 0)):
        runs += 1
        prob = _Problem(scene, z0, z1, k, samples, buffer, mid, half, screen * scene.module.batten,
                        model, smooth)  # fmt: skip
        z, feasible, converged = _SOLVERS[solver](prob, (wp[1:-1] - mid) / half, int(maxiter))
        if z is None:
            history.append(f"waypoint optimisation round {runs}: a trial does not assemble")
            break
        target = mid + half * z
        target[0], target[-1] = wp[0], wp[-1]
        taken, failed = None, []
        for t in steps:
            trial = wp + float(t) * (target - wp)
            trial[0], trial[-1] = wp[0], wp[-1]
            trial_value = cost((trial - mid) / half)
            if trial_value >= value * (1 - 1e-12):
                break  # a shorter step is no lower (the objective is convex in the step)
            trial_certs = []
            for a, b in itertools.pairwise(trial):  # up to the first edge that fails
                trial_certs.append(edge_certificate(checker, a, b))
                if not trial_certs[-1].certified:
                    failed.append(f"step {t:.3g}: edge {len(trial_certs) - 1} "
                                  f"{trial_certs[-1].reason}")  # fmt: skip
                    break
            else:
                taken = (float(t), trial, trial_value, trial_certs)
                break
        history.append(
            f"waypoint optimisation round {runs} ({k} waypoints, {samples} samples an edge, "
            f"{solver} {'converged' if converged else 'stopped'}, "
            f"{'feasible' if feasible else 'infeasible'}): " + "; ".join(failed)
            + ("; " if failed else "") + ("no certified lower step" if taken is None else
               f"step {taken[0]:.3g}, max-norm length {_max_norm_length(wp):.4g} -> "
               f"{_max_norm_length(taken[1]):.4g}")
        )  # fmt: skip
        if taken is None and not failed:  # the answer is no lower: a local optimum
            break
        if taken is None or taken[0] < 1.0:
            samples *= 2  # the samples missed a dip between them: more, from the step taken
        if taken is None:
            continue
        t, wp, new_value, certs = taken
        gain = (value - new_value) / value
        value = new_value
        if (t == 1.0 and converged) or gain < 1e-3 or _max_norm_length(wp) <= bound * (1 + 1e-9):
            break
    if not certs:
        return OptimisedWaypoints(given, [], _max_norm_length(given), runs, history)
    return OptimisedWaypoints(wp, certs, _max_norm_length(wp), runs, history)
