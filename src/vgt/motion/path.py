r"""A clear path in actuator space: the straight move, or a detour over a few waypoints.

The path is a polyline ``start, w_1, ..., w_K, goal`` in actuator space
(``3n`` lengths). The straight move (``K = 0``) is tried first. If its
continuous check fails, waypoints are found by trajectory optimisation
(scipy's SLSQP): in stroke-normalised coordinates ``z = (q - q_mid) / (q_half)``,

.. math::
    \min_{w_1..w_K} \sum_{i=0}^{K} \|z_{i+1} - z_i\|_8^2
    \quad \text{s.t.} \quad m_o(q(\text{sample}_j)) \ge b \;\; \forall j, o,
    \qquad |z| \le 1 - \epsilon,

with ``m_o`` the margin to obstacle ``o`` (:mod:`vgt.motion.clearance`),
capped at ``0.3 batten`` (the same feasible set; exact gradients from the
compiled chain model, :func:`~vgt.motion.margin_jacobian.capped_margins`), at
``samples`` points along each edge and ``b`` a small buffer so that the
continuous check, which is stricter than the samples, can succeed. Each edge's
duration is set by its largest actuator move (the max-norm); the 8-norm is a
smooth stand-in for it, and squaring spreads the waypoints evenly, so that the
fixed cost of stopping at each waypoint is shared. The problem is not convex:
SLSQP finds a local optimum, so it is started from the straight line and from
seeded random perturbations of it, for ``K = 1, 2, 3``, and the first solution
whose every edge passes the continuous check is kept. None found is reported, not hidden.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from ..planning.physical.compiled_model import chain_model
from ..scene import Scene
from .clearance import SegmentCertificate, certify_segment, clearance
from .margin_jacobian import capped_margins

__all__ = ["PathResult", "find_path"]

_P = 8  # edge length in the p-norm: close to the max-norm that sets each edge's duration
_CAP = 0.3  # margins are capped at this times the batten (the same feasible set)


@dataclass(frozen=True)
class PathResult:
    """A polyline in actuator space and its continuous clearance certificates.

    Attributes
    ----------
    waypoints : array, shape (K + 2, n, 3)
        ``start``, the intermediate waypoints, ``goal`` (length unit).
    certificates : list of SegmentCertificate, length K + 1
        Continuous check of each edge.
    success : bool
        Every edge certified.
    method : str
        ``"straight"`` or ``"waypoints"``.
    message : str
        What was tried and what was found.
    attempts : int
        Searches made: SLSQP runs here, compiled searches in
        :func:`~vgt.motion.detour.find_detour` (0 for the straight move).
    history : list of str
        What each search found.
    stage_times_s : dict
        Wall time of the search's stages (s), where the search reports them.
    """

    waypoints: np.ndarray
    certificates: list[SegmentCertificate]
    success: bool
    method: str
    message: str
    attempts: int = 0
    history: list[str] = field(default_factory=list)
    stage_times_s: dict[str, float] = field(default_factory=dict)


def _certify_all(scene: Scene, waypoints: np.ndarray, **opts) -> list[SegmentCertificate]:
    certs = []
    for a, b in itertools.pairwise(waypoints):
        cert = certify_segment(scene, a, b, **opts)
        certs.append(cert)
        if not cert.certified:
            break
    return certs


def find_path(
    scene: Scene,
    start,
    goal,
    *,
    max_waypoints: int = 3,
    restarts: int = 6,
    samples: int = 16,
    buffer: float | None = None,
    seed: int = 0,
    certify_options: dict | None = None,
    maxiter: int = 100,
) -> PathResult:
    """Find a path from ``start`` to ``goal`` whose every configuration is clear.

    Parameters
    ----------
    scene : Scene
    start, goal : array, shape (n, 3)
        Actuator lengths (length unit); both must be clear and within stroke.
    max_waypoints : int
        Largest number ``K`` of intermediate waypoints tried.
    restarts : int
        Random starting points per ``K`` besides the straight line.
    samples : int
        Margin samples per edge in the optimisation's constraints.
    buffer : float, optional
        Margin required at those samples (length unit); default
        ``0.01 * batten``, capped at half the start and goal margins.
    seed : int
        Seed of the random perturbations.
    certify_options : dict, optional
        Passed to :func:`~vgt.motion.clearance.certify_segment`.
    maxiter : int
        SLSQP iteration limit.

    Returns
    -------
    PathResult
    """
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    opts = certify_options or {}
    straight = np.stack([start, goal])
    certs = _certify_all(scene, straight, **opts)
    if certs[-1].certified:
        return PathResult(straight, certs, True, "straight", "the straight move is clear")
    history = [f"straight move: {certs[-1].reason}"]
    detour = _Detour(scene, start, goal, samples, buffer)
    rng = np.random.default_rng(seed)
    attempts = 0
    for k in range(1, max_waypoints + 1):
        base = detour.z0 + (np.arange(1, k + 1) / (k + 1))[:, None, None] * (detour.z1 - detour.z0)
        guesses = [base]
        for _ in range(restarts):
            guesses.append(np.clip(base + rng.normal(0.0, 0.4, base.shape), -0.9, 0.9))
        for guess in guesses:
            attempts += 1
            wp, note = detour.solve(k, guess, maxiter)
            if wp is None:
                history.append(f"K={k}: SLSQP {note} (infeasible)")
                continue
            certs = _certify_all(scene, wp, **opts)
            if all(c.certified for c in certs) and len(certs) == k + 1:
                msg = (
                    f"the straight move collides; a detour over {k} waypoint(s) "
                    f"passes the continuous check (SLSQP run {attempts})"
                )
                return PathResult(wp, certs, True, "waypoints", msg, attempts, history)
            history.append(f"K={k}: edge {len(certs) - 1} {certs[-1].reason}")
    msg = (
        f"no clear path found: the straight move collides and {attempts} SLSQP runs "
        f"over 1..{max_waypoints} waypoints gave no path passing the continuous check"
    )
    return PathResult(straight, certs, False, "none", msg, attempts, history)


class _Detour:
    """The waypoint problem of :func:`find_path` in stroke-normalised coordinates ``z``."""

    eps = 1e-3  # waypoints stay this far (normalised) inside the stroke

    def __init__(self, scene: Scene, start, goal, samples: int, buffer: float | None):
        geom = scene.module
        lo, hi = geom.stroke
        self.scene = scene
        self.start, self.goal = start, goal
        self.mid, self.half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        self.z0, self.z1 = (start - self.mid) / self.half, (goal - self.mid) / self.half
        self.shape = start.shape
        self.ts = np.arange(1, samples + 1) / (samples + 1)
        need = scene.planner.clearance
        m_ends = float(min(clearance(scene, start), clearance(scene, goal))) - need
        b = 0.01 * geom.batten if buffer is None else float(buffer)
        self.b = min(b, 0.5 * m_ends)
        self.cap = max(_CAP * geom.batten, 2.0 * self.b)  # margins beyond: constant rows
        self.model = chain_model(scene)
        self._last: tuple = (None, None)

    def polyline(self, x, k):
        """``z0``, the ``k`` waypoints of ``x``, ``z1``: shape (k + 2, n, 3)."""
        return np.concatenate([self.z0[None], x.reshape(k, *self.shape), self.z1[None]])

    def objective(self, x, k):
        """Sum over edges of the squared 8-norm of the edge."""
        d = np.diff(self.polyline(x, k), axis=0).reshape(k + 1, -1)
        n = (np.abs(d) ** _P).sum(axis=1) ** (1 / _P)
        return float((n * n).sum())

    def objective_grad(self, x, k):
        """Gradient of :meth:`objective` with respect to ``x``."""
        d = np.diff(self.polyline(x, k), axis=0).reshape(k + 1, -1)
        n = (np.abs(d) ** _P).sum(axis=1) ** (1 / _P)
        safe = np.where(n > 0, n, 1.0)[:, None]
        gd = 2.0 * safe ** (2 - _P) * np.abs(d) ** (_P - 1) * np.sign(d)  # d f / d d_i
        return (gd[:-1] - gd[1:]).ravel()

    def _samples(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Edge and weight of every constrained sample: ``samples`` per edge, then the waypoints."""
        s = self.ts.size
        edge = np.concatenate([np.repeat(np.arange(k + 1), s), np.arange(k)])
        return edge, np.concatenate([np.tile(self.ts, k + 1), np.ones(k)])

    def _margins(self, x, k, with_grad: bool):
        key = (x.tobytes(), k)
        if self._last[0] == key and (self._last[1][1] is not None or not with_grad):
            return self._last[1]  # SLSQP asks for the values and the Jacobian at one point
        p = self.polyline(x, k)
        edge, w = self._samples(k)
        w3 = w[:, None, None]
        q = self.mid + self.half * ((1 - w3) * p[edge] + w3 * p[edge + 1])
        out = capped_margins(self.model, q, self.scene.planner.clearance, self.cap, with_grad)
        self._last = (key, out)
        return out

    def constraint(self, x, k):
        """Capped margins less the buffer at the edge samples and the waypoints (>= 0: clear)."""
        try:
            m, _ = self._margins(x, k, False)
        except ValueError:  # not assembled: strongly infeasible
            return np.full(len(self.scene.obstacles) * (len(self.ts) * (k + 1) + k), -1e3)
        return (m - self.b).ravel()

    def constraint_jac(self, x, k):
        """The exact Jacobian of :meth:`constraint` (zero rows where the cap holds)."""
        n_obs, dim = len(self.scene.obstacles), self.start.size
        edge, w = self._samples(k)
        jac = np.zeros((edge.size, n_obs, k * dim))
        try:
            _, g = self._margins(x, k, True)
        except ValueError:
            return jac.reshape(-1, k * dim)
        for row, (i, t) in enumerate(zip(edge, w, strict=True)):
            for node, wt in ((i, 1 - t), (i + 1, t)):
                if 1 <= node <= k and wt != 0:
                    jac[row, :, (node - 1) * dim : node * dim] += wt * self.half * g[row]
        return jac.reshape(-1, k * dim)

    def solve(self, k: int, guess: np.ndarray, maxiter: int):
        """SLSQP from ``guess``: (waypoints (k + 2, n, 3), message), or (None, message)."""
        eps = self.eps
        res = scipy.optimize.minimize(
            self.objective,
            guess.ravel(),
            args=(k,),
            jac=self.objective_grad,
            method="SLSQP",
            bounds=[(-1 + eps, 1 - eps)] * (k * self.start.size),
            constraints=[
                {"type": "ineq", "fun": self.constraint, "jac": self.constraint_jac, "args": (k,)}
            ],
            options={"maxiter": maxiter, "ftol": 1e-9},
        )
        x = np.clip(res.x, -1 + eps, 1 - eps)
        if self.constraint(x, k).min() < -1e-9 * max(1.0, self.b):
            return None, res.message
        wp = self.mid + self.half * self.polyline(x, k)
        wp[0], wp[-1] = self.start, self.goal  # exact ends
        return wp, res.message
