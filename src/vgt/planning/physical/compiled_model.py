"""The structured planner's chain model on compiled kernels (same results as the numpy one).

:class:`CompiledChainModel` is a :class:`~vgt.planning.physical.chain_model.ChainModel`
whose evaluation, derivatives, second derivatives and curvature terms run in the
numba kernels of :mod:`vgt.compiled`: one kernel call where the numpy model makes
tens of numpy calls. The numpy model stays the reference (the tests compare the
two on random configurations) and the fallback: a configuration whose modules do
not converge by Newton from the previous angles is evaluated by the numpy code
(continuation, or the :class:`~vgt.errors.AssemblyError` naming the module).

:func:`chain_model` picks the compiled model when every obstacle of the scene
has a kernel.
"""

from __future__ import annotations

import numpy as np

from ...chain import ChainPose, chain_fk
from ...compiled.chain_terms import (
    frame_rates,
    joint_levels,
    pair_rows,
    point_jacobians,
    tip_normal_jacobians,
    tip_normal_terms,
    weighted_hessian,
)
from ...compiled.clearance import clearance_world, screen_pairs
from ...compiled.distance import pack_obstacles
from ...compiled.kinematics import chain_derivatives, chain_second, chain_state
from ...compiled.sqp_terms import lagrangian_curvature
from ...scene import Scene
from ...truss import world_joints
from .chain_model import ChainModel, ChainPoint

__all__ = ["CompiledChainModel", "chain_model"]


def chain_model(scene: Scene, obstacles=None) -> ChainModel:
    """The compiled model when every obstacle has a kernel, else the numpy one."""
    obs = tuple(scene.obstacles if obstacles is None else obstacles)
    if pack_obstacles(obs) is None:
        return ChainModel(scene, obs)
    return CompiledChainModel(scene, obs)


class CompiledChainModel(ChainModel):
    """:class:`ChainModel` on the kernels of :mod:`vgt.compiled` (module docstring)."""

    def __init__(self, scene: Scene, obstacles=None) -> None:
        super().__init__(scene, obstacles)
        packed = pack_obstacles(self.obstacles)
        if packed is None:
            raise ValueError("an obstacle of this scene has no compiled distance")
        self._kinds, self._params = packed
        self._ob_centre = np.ascontiguousarray(self.ob_centre, dtype=float)
        self._ob_radius = np.ascontiguousarray(self.ob_radius, dtype=float)
        self._members = np.ascontiguousarray(self.member_index, dtype=np.int64)
        self._member_module = np.ascontiguousarray(self.member_module, dtype=np.int64)
        self._level, self._local = joint_levels(self.n)

    # ------------------------------------------------------------------ evaluation

    def evaluate(
        self, x: np.ndarray, required: float, slack: float, derivatives: bool = True
    ) -> ChainPoint:
        """As :meth:`ChainModel.evaluate`."""
        self.n_evaluations += 1
        g, n = self.geom, self.n
        x = np.array(x, dtype=float).ravel()
        act = x.reshape(n, 3)
        state = chain_state(g, act, self._angles)
        if state is None:  # Newton failed: the numpy path decides (continuation, or the error)
            pose = chain_fk(g, act, initial=self._angles)
            points, parent = world_joints(g, pose)
        else:
            points, parent = state.points, state.parent
            pose = ChainPose(state.nodes, state.rotations, state.theta, np.asarray(state.residual))
        nodes, rots, theta = pose.nodes, pose.rotations, pose.angles
        self._angles = theta
        chords = np.empty((n, 3))
        chords[0] = nodes[0]
        chords[1:] = np.einsum("nji,nj->ni", parent[1:], nodes[1:] - nodes[:-1])
        within = required + self.rho + slack
        pairs, dist, ga, gb = screen_pairs(
            points,
            self._members,
            self._member_module,
            nodes,
            self._kinds,
            self._params,
            self._ob_centre,
            self._ob_radius,
            within,
        )
        n3 = 3 * n
        z3 = np.zeros((3, n3))
        pt = ChainPoint(
            x,
            nodes,
            nodes[-1].copy(),
            z3,
            rots[-1][:, 0].copy(),
            z3,
            z3,
            pairs,
            dist - self.rho,
            np.zeros((len(pairs), n3)),
            chords,
            np.zeros((n, 3, 3)),
            theta,
            parent,
            np.zeros((n, 3, 3)),
            pose,
            points,
            ga,
            gb,
        )
        pt.complete = False
        return self.complete(pt) if derivatives else pt

    def complete(self, pt: ChainPoint) -> ChainPoint:
        """As :meth:`ChainModel.complete`."""
        if pt.complete:
            return pt
        dtop, om_loc, dg, dh = chain_derivatives(self.geom, pt.x.reshape(self.n, 3), pt.angles)
        w_pos, w_rot = frame_rates(pt.parent, dtop, om_loc)
        pt.tip_jacobian, pt.omega, pt.normal_jacobian = tip_normal_jacobians(
            w_pos, w_rot, pt.nodes, pt.tip, pt.normal
        )
        if len(pt.pairs):
            e = pt.pairs[:, 1]
            pt.clearance_jacobian = pair_rows(
                pt.points,
                self._members[e, 0],
                pt.pair_ga,
                self._members[e, 1],
                pt.pair_gb,
                pt.nodes,
                pt.parent,
                w_pos,
                w_rot,
                dg,
                dh,
                self._level,
                self._local,
            )
        pt.chord_jacobian, pt.local_omega, pt.dg, pt.dh = dtop, om_loc, dg, dh
        pt.w_pos, pt.w_rot = w_pos, w_rot
        pt.complete = True
        return pt

    def point_jacobians(self, pt: ChainPoint, idx: np.ndarray) -> np.ndarray:
        """As :meth:`ChainModel.point_jacobians`."""
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        return point_jacobians(
            pt.points, idx, pt.nodes, pt.parent, pt.w_pos, pt.w_rot, pt.dg, pt.dh,
            self._level, self._local,
        )  # fmt: skip

    # ------------------------------------------------------------------ second derivatives

    def local_second(self, pt: ChainPoint) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`ChainModel.local_second`, but exact (differentiated analytically).

        They agree to the central differences' own error (about 1e-10 relative).
        """
        got = chain_second(self.geom, pt.x.reshape(self.n, 3), pt.angles)
        assert got is not None  # the exact derivatives always exist
        d2top, domega, pt.d2g, pt.d2h = got
        return d2top, domega

    def weighted_hessian(
        self, pt: ChainPoint, mu_tip: np.ndarray, mu_normal: np.ndarray, second=None, extra=None
    ) -> np.ndarray:
        """As :meth:`ChainModel.weighted_hessian`."""
        n = self.n
        with_tip, with_normal = bool(np.any(mu_tip)), bool(np.any(mu_normal))
        m_extra = 0 if extra is None else len(extra[1])
        count = with_tip + with_normal + m_extra
        if not count:
            return np.zeros((3 * n, 3 * n))
        jacs, pts, is_dir, levels, mus, t = tip_normal_terms(
            count, n, pt.tip, pt.tip_jacobian, np.asarray(mu_tip, float),
            pt.normal, pt.normal_jacobian, np.asarray(mu_normal, float),
        )  # fmt: skip
        if extra is not None:
            jacs[t:], pts[t:], levels[t:], mus[t:] = extra
        d2top, domega = self.local_second(pt) if second is None else second
        return weighted_hessian(
            pt.omega, pt.nodes, pt.parent, d2top, domega, jacs, pts, is_dir, levels, mus
        )

    def clearance_terms(self, pt: ChainPoint, weights: np.ndarray):
        """As :meth:`ChainModel.clearance_terms`."""
        n3 = 3 * self.n
        scale = float(np.abs(weights).max(initial=0.0))
        sel = np.flatnonzero(np.abs(weights) > 1e-9 * scale) if scale > 0 else np.zeros(0, int)
        if not sel.size:
            return None, np.zeros((n3, n3))
        if pt.d2g is None:
            self.local_second(pt)
        e = pt.pairs[sel, 1]
        ia = np.ascontiguousarray(self._members[e, 0])
        ib = np.ascontiguousarray(self._members[e, 1])
        ga = np.ascontiguousarray(pt.pair_ga[sel])
        gb = np.ascontiguousarray(pt.pair_gb[sel])
        w = np.ascontiguousarray(weights[sel], dtype=float)
        world, jab = clearance_world(
            pt.points, ia, ib, np.ascontiguousarray(pt.pairs[sel, 0]), ga, gb, w,
            self._kinds, self._params, 1e-4 * self.geom.batten, pt.nodes, pt.parent,
            pt.w_pos, pt.w_rot, pt.dg, pt.dh, pt.d2g, pt.d2h, self._level, self._local,
        )  # fmt: skip
        idx = np.concatenate([ia, ib])
        mus = np.concatenate([w[:, None] * ga, w[:, None] * gb])
        return (jab, pt.points[idx], self._level[idx], mus), world

    def lagrangian_curvature(
        self, pt: ChainPoint, mu_tip: np.ndarray, mu_normal: np.ndarray, second, weights
    ) -> np.ndarray:
        """As :meth:`ChainModel.lagrangian_curvature`, in one kernel call."""
        if pt.d2g is None:
            self.local_second(pt)
        d2top, domega = second
        return lagrangian_curvature(
            np.asarray(mu_tip, float), np.asarray(mu_normal, float),
            np.ascontiguousarray(weights, dtype=float), pt.pairs, self._members, pt.points,
            pt.pair_ga, pt.pair_gb, self._kinds, self._params, 1e-4 * self.geom.batten, pt.tip,
            pt.tip_jacobian, pt.normal, pt.normal_jacobian, pt.omega, pt.nodes, pt.parent,
            pt.w_pos, pt.w_rot, pt.dg, pt.dh, pt.d2g, pt.d2h, self._level, self._local, d2top,
            domega,
        )  # fmt: skip
