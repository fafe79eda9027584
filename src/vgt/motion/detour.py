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
edge that fails is not a result. ``tries`` seeds are searched; their detours
are scored shortest (max-norm length) first, with ``score`` (the smooth
planner's duration of the fitted, timed curve), until one scores finite.
If it is not good enough, a short SLSQP waypoint optimisation (``polish`` iterations,
started from the best, not from many starts) minimises the max-norm length
under the margins sampled along the edges (exact Jacobians from the
compiled chain model); its result is kept only if every edge is certified
and it scores better.
"""

from __future__ import annotations

import contextlib
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from ..distance import pack_obstacles
from ..errors import InputError
from ..kernels import detour as kdetour
from ..kernels.distance import PARAM_SIZE
from ..planning.physical.chain_model import ChainModel, obstacle_bounding_spheres
from ..planning.physical.compiled_model import chain_model
from ..scene import Scene
from ..truss import member_table
from .clearance import SegmentCertificate, certify_segment, clearance
from .margin_jacobian import capped_margins
from .path import PathResult

__all__ = ["KERNEL_STAGES", "compiled_checker", "edge_certificate", "find_detour"]

#: The stages of the compiled search whose wall times :func:`find_detour` reports.
KERNEL_STAGES = ("rrt", "shortcut", "pull")

_MU = 1e-3  # the polish's weight of the squared edge lengths (spreads the waypoints)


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
    step: float | None = None,
    factors=(np.inf,),
    max_nodes: int = 1000,
    shortcuts: int = 30,
    partials: int = 20,
    sweeps: int = 4,
    screen: float = 0.3,
    buffer: float | None = None,
    score: Callable[[np.ndarray], float] | None = None,
    good_enough: float = np.inf,
    polish: int = 10,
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
    step : float, optional
        Largest RRT-Connect edge, Euclidean in actuator space (length unit);
        default a quarter of the stroke.
    factors : sequence of float
        The search's cones (``vgt.kernels.detour.Checker.plan``): the
        detour's max-norm length is first sought within the first times the
        straight move's, ...; ``inf`` for no bound.
    max_nodes : int
        Nodes of both trees together before a search gives up a cone.
    shortcuts : int
        Random shortcut tries per search.
    partials : int
        Random partial shortcut tries per search (one actuator or module).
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
        A score over which the polish is tried.
    polish : int
        With ``score``, when the best is over ``good_enough``: SLSQP
        iterations of a waypoint optimisation started from it (the max-norm
        length under the sampled margins, exact Jacobians); its result is kept
        when every edge is certified and it scores better (0: none).
    stage : callable, optional
        ``stage(name)`` returns a context manager that times a stage; the
        edge certificates are timed as ``"certify"``, the polish as ``"polish"``.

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
    try:
        checker = compiled_checker(scene)
    except InputError:  # an obstacle without a compiled distance: only the straight move
        with timed("certify"):
            cert = certify_segment(scene, start, goal)
        if cert.certified:
            return PathResult(straight, [cert], True, "straight", "the straight move is clear")
        raise
    with timed("certify"):
        cert = edge_certificate(checker, start, goal)
    if cert.certified:
        return PathResult(straight, [cert], True, "straight", "the straight move is clear")
    geom = scene.module
    if buffer is None:
        m_ends = float(min(clearance(scene, start), clearance(scene, goal)))
        buffer = min(0.01 * geom.batten, 0.5 * (m_ends - scene.planner.clearance))
    lo, hi = geom.stroke
    step = 0.25 * (hi - lo) if step is None else float(step)
    history, best, attempts = [f"straight move: {cert.reason}"], None, 0
    seconds = dict.fromkeys(KERNEL_STAGES, 0.0)
    found = []  # (max-norm length, seed, waypoints, certificates)
    for k in range(max(1, int(tries))):
        attempts += 1
        status, wp, info = checker.plan(
            np.ascontiguousarray(start), np.ascontiguousarray(goal), int(seed) + k,
            step=step, factors=tuple(float(f) for f in factors), max_nodes=int(max_nodes),
            buffer=max(float(buffer), 0.0), shortcuts=int(shortcuts), partials=int(partials),
            sweeps=int(sweeps), cap=float(screen) * geom.batten,
        )  # fmt: skip
        for name in KERNEL_STAGES:
            seconds[name] += info[f"{name}_s"]
        if status != kdetour.PLAN_FOUND:
            why = "an end has less margin than the buffer" if status == kdetour.PLAN_BAD_END else (
                f"RRT-Connect met no connection in {info['nodes']} nodes")  # fmt: skip
            history.append(f"seed {int(seed) + k}: {why}")
            continue
        with timed("certify"):
            certs = [edge_certificate(checker, a, b) for a, b in itertools.pairwise(wp)]
        if not all(c.certified for c in certs):
            history.append(f"seed {int(seed) + k}: an edge fails the check without the buffer")
            continue
        length = float(np.abs(np.diff(wp, axis=0)).reshape(len(wp) - 1, -1).max(axis=1).sum())
        history.append(
            f"seed {int(seed) + k}: {len(wp) - 2} waypoint(s) from {info['rrt_vertices']} "
            f"(RRT-Connect, {info['nodes']} nodes, {info['edges']} edge checks), max-norm "
            f"length {length:.4g}"
        )
        found.append((length, int(seed) + k, wp, certs))
    # the shortest first: scored (with ``score``, a fit and a timing each) until one is good
    for length, k, wp, certs in sorted(found, key=lambda f: (f[0], f[1])):
        value = length if score is None else float(score(wp))
        history.append(f"seed {k}: score {value:.4g}")
        if np.isfinite(value) and (best is None or value < best[0]):
            best = (value, wp, certs)
        if best is not None:  # the shortest that scores: the polish may improve it
            break
    if best is not None and score is not None and best[0] > good_enough and polish > 0:
        with timed("polish"):  # a short SLSQP from the best, kept if certified and better
            wp = _polish(scene, best[1], max(float(buffer), 0.0), int(polish))
        if wp is not None:
            with timed("certify"):
                certs = [edge_certificate(checker, a, b) for a, b in itertools.pairwise(wp)]
            value = float(score(wp)) if all(c.certified for c in certs) else np.inf
            history.append(f"SLSQP polish ({int(polish)} iterations): score {value:.4g}")
            if value < best[0]:
                best = (value, wp, certs)
    if best is None:
        with timed("certify"):
            cert = certify_segment(scene, start, goal)  # every breakpoint of the failure
        msg = f"no clear detour found: {attempts} compiled searches (RRT-Connect, shortcuts)"
        return PathResult(straight, [cert], False, "none", msg, attempts, history, seconds)
    value, wp, certs = best
    msg = (
        f"the straight move collides; a detour over {len(wp) - 2} waypoint(s) (score "
        f"{value:.4g}) passes the continuous check ({attempts} compiled searches)"
    )
    return PathResult(wp, certs, True, "waypoints", msg, attempts, history, seconds)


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

    def objective(self, x):
        p, r = self.split(x)
        d = np.diff(p, axis=0).reshape(self.k + 1, -1)
        return float(r.sum() + _MU * (d * d).sum())

    def objective_grad(self, x):
        p, _ = self.split(x)
        d = np.diff(p, axis=0).reshape(self.k + 1, -1)
        gz = 2 * _MU * (d[:-1] - d[1:])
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
            jac = np.zeros((len(ends), n_obs, self.k * self.dim + self.k + 1))
            for row, (i, t) in enumerate(ends):
                for node, wt in ((i, 1 - t), (i + 1, t)):
                    if 1 <= node <= self.k and wt != 0:
                        cols = slice((node - 1) * self.dim, node * self.dim)
                        jac[row, :, cols] += wt * self.half * g[row]
            out = (values, jac.reshape(-1, jac.shape[-1]))
        self._last = (key, out)
        return out


def _solve(prob: _Problem, guess: np.ndarray, maxiter: int):
    """One SLSQP run; returns the waypoints (normalised) or None if infeasible."""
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
    except ValueError:  # a trial point that does not assemble
        return None, "assembly"
    x = np.clip(res.x, [b[0] for b in bounds], [b[1] for b in bounds])
    if cons(x).min() < -1e-9:
        return None, f"SLSQP {res.message} (infeasible)"
    return prob.split(x)[0], None


def _polish(scene: Scene, waypoints: np.ndarray, buffer: float, maxiter: int, samples: int = 12):
    r"""SLSQP from a certified polyline: waypoints (K + 2, n, 3) of least max-norm length, or None.

    In stroke-normalised coordinates ``z``,
    :math:`\min \sum_i r_i + \mu \sum_i \|z_{i+1} - z_i\|^2` with
    ``-r_i <= (z_{i+1} - z_i)_j <= r_i`` and the
    margins, capped at ``0.3 batten`` with their exact Jacobians from the
    compiled chain model, at least ``buffer`` at ``samples`` points of every
    edge and at the waypoints.
    """
    lo, hi = scene.module.stroke
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    start, goal = waypoints[0], waypoints[-1]
    k = len(waypoints) - 2
    prob = _Problem(scene, (start - mid) / half, (goal - mid) / half, k, samples, buffer, mid,
                    half, 0.3 * scene.module.batten)  # fmt: skip
    z, _ = _solve(prob, (waypoints[1:-1] - mid) / half, maxiter)
    if z is None:
        return None
    wp = mid + half * z
    wp[0], wp[-1] = start, goal
    return wp
