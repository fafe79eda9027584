r"""Detour waypoints for a motion that does not stop: exact Jacobians, max-norm length.

A motion that never stops cruises along its path, so its duration is about
the path's length in the max-norm of actuator space divided by the velocity
limit. The waypoints ``w_1..w_K`` (in stroke-normalised coordinates ``z``)
therefore minimise that length, written with epigraph variables ``r_i`` so the
problem is smooth:

.. math::
    \min_{z, r} \sum_{i=0}^{K} r_i + \mu \sum_i \|z_{i+1} - z_i\|_2^2
    \quad \text{s.t.} \quad -r_i \le (z_{i+1} - z_i)_j \le r_i,\;
    m_o(q(\text{sample})) \ge b,\; |z| \le 1 - \epsilon,

``m_o`` the per-obstacle margin at ``samples`` points on every edge and at the
waypoints, capped at ``screen`` (the same feasible set), measured with its
exact gradient by the compiled chain model
(``vgt.planning.physical.compiled_model``) on the member x obstacle pairs
within the screen (zero rows where the cap holds); the
small ``mu`` spreads the waypoints. SLSQP (scipy) solves it from the straight
line and seeded perturbations, for ``K = 1 .. max_waypoints``; a solution
whose edges are clear at the samples but fail the continuous check is solved
again from itself with more samples (:data:`DENSER`); every solution whose
edges pass the continuous check is a candidate, and the shortest wins
(the search stops at the first ``K`` whose candidate is no better than the
previous one).
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from ..planning.physical.chain_model import ChainModel
from ..planning.physical.compiled_model import chain_model
from ..scene import Scene
from .clearance import certify_segment, clearance
from .margin_jacobian import capped_margins
from .path import PathResult

__all__ = ["find_detour"]

_MU = 1e-3

#: A solution clear at its samples whose edges are not certified is solved again from
#: itself with these many times the samples (a warm start), before the next guess.
DENSER = (3,)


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


def find_detour(
    scene: Scene,
    start,
    goal,
    *,
    max_waypoints: int = 3,
    restarts: int = 4,
    samples: int = 12,
    seed: int = 0,
    maxiter: int = 100,
    score=None,
    screen: float = 0.3,
    stage=None,
) -> PathResult:
    """A certified polyline ``start -> goal`` of least max-norm length (local optimum).

    Parameters
    ----------
    scene : Scene
    start, goal : array, shape (n, 3)
        Clear, in-stroke actuator lengths (length unit).
    max_waypoints : int
        Largest number of intermediate waypoints.
    restarts : int
        Seeded perturbations of the straight line per waypoint count.
    samples : int
        Margin samples per edge in the constraints.
    seed : int
    maxiter : int
        SLSQP iteration limit.
    screen : float
        Samples whose margins all exceed ``screen * batten`` get constant
        (zero-gradient) constraint rows: far from binding, they cost a
        Jacobian each and do not shape the step; their values stay exact, so
        a step that brings one near is caught at the next iterate.
    score : callable, optional
        ``score(waypoints) -> float`` ranks the certified candidates (smaller
        is better; ``inf`` rejects one); default their max-norm length.
    stage : callable, optional
        ``stage(name)`` returns a context manager that times a stage; the
        edge certificates are timed as ``"certify"``.

    Returns
    -------
    PathResult
        ``method`` is ``"straight"`` or ``"waypoints"`` on success.
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    timed = stage if stage is not None else (lambda name: contextlib.nullcontext())
    with timed("certify"):
        cert = certify_segment(scene, start, goal)
    straight = np.stack([start, goal])
    if cert.certified:
        return PathResult(straight, [cert], True, "straight", "the straight move is clear")
    lo, hi = scene.module.stroke
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    m_ends = float(min(clearance(scene, start), clearance(scene, goal))) - scene.planner.clearance
    buffer = min(0.01 * scene.module.batten, 0.5 * m_ends)
    rng = np.random.default_rng(seed)
    history, best, attempts = [f"straight move: {cert.reason}"], None, 0
    for k in range(1, max_waypoints + 1):
        prob = _Problem(scene, (start - mid) / half, (goal - mid) / half, k, samples, buffer,
                        mid, half, screen * scene.module.batten)  # fmt: skip
        base = prob.z0 + (np.arange(1, k + 1) / (k + 1))[:, None, None] * (prob.z1 - prob.z0)
        guesses = [base] + [
            np.clip(base + rng.normal(0.0, 0.3, base.shape), -0.9, 0.9) for _ in range(restarts)
        ]
        for guess in guesses:
            attempts += 1
            z, why = _solve(prob, guess, maxiter)
            if z is None:
                history.append(f"K={k}: {why}")
                continue
            for dense in (1, *DENSER):
                if dense > 1:  # clear at the samples, not between: more samples, warm started
                    finer = dataclasses.replace(prob, samples=dense * samples, _last=(None, None))
                    attempts += 1
                    z, why = _solve(finer, z[1:-1], maxiter)
                    if z is None:
                        history.append(f"K={k}, {dense}x samples: {why}")
                        break
                wp = mid + half * z
                wp[0], wp[-1] = start, goal
                with timed("certify"):
                    certs = [certify_segment(scene, a, b) for a, b in itertools.pairwise(wp)]
                if all(c.certified for c in certs):
                    break
                history.append(f"K={k}, {dense}x samples: an edge is not certified")
            if z is None or not all(c.certified for c in certs):
                continue
            length = float(np.abs(np.diff(wp, axis=0)).reshape(k + 1, -1).max(axis=1).sum())
            length = length if score is None else float(score(wp))
            improved = best is None or length < best[0]
            if improved:
                best = (length, wp, certs, k)
            break
        else:
            continue
        if not improved:  # one more waypoint did not help: more will not either (usually)
            break
    if best is None or not np.isfinite(best[0]):
        msg = f"no clear detour found: {attempts} SLSQP runs over 1..{max_waypoints} waypoints"
        return PathResult(straight, [cert], False, "none", msg, attempts, history)
    length, wp, certs, k = best
    msg = (
        f"the straight move collides; a detour over {k} waypoint(s) (score {length:.4g}) "
        f"passes the continuous check ({attempts} SLSQP runs)"
    )
    return PathResult(wp, certs, True, "waypoints", msg, attempts, history)
