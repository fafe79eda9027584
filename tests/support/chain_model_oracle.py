r"""A numpy model of the structured planner's chain: the tests' oracle of the compiled one.

:class:`ChainModel` computes, with numpy, what
:class:`~vgt.planning.physical.compiled_model.CompiledChainModel` computes in the
kernels of :mod:`vgt.kernels` (``chain_point``, ``chain_terms``, ``clearance``):
not a run-time path (the planner builds the compiled model only); the tests
compare the two with tolerances (tests/test_compiled_model.py), and this one
with finite differences and the truss Jacobians (tests/test_physical_structured.py).

At one configuration ``x`` (the ``3n`` actuator lengths) it gives what an SQP
iteration needs, each in O(n) (plus O(n) per member x obstacle pair that
survives the screen):

- the tip ``O_n`` and the end-plate normal ``n_t = R_n n0`` with their
  Jacobians, from the world-frame module rates ``v_j`` (translation of frame
  ``j`` per unit actuator rate) and ``omega_j`` (its rotation):
  ``d tip / d l_j = v_j + omega_j x (tip - O_j)``, ``d n_t / d l_j = omega_j x n_t``;
- the exact second derivatives of both contracted with a weight vector
  ``mu`` (the Hessian of ``mu . tip`` or ``mu . n_t``). For modules
  ``i < j`` the whole chain after frame ``i`` turns rigidly, so
  ``d^2 tip / dl_i dl_j = omega_i x (d tip / dl_j)`` (the Jacobi identity
  folds the three terms into one); the blocks of one module need the
  module's own second derivatives, taken by central differences of its
  analytic Jacobian (:func:`vgt.module.jacobian`);
- the clearance ``d_{b,e} - rho`` of the member x obstacle pairs that a
  bounding-sphere screen cannot rule out, with their Jacobian rows: a pair
  whose member's bounding sphere (centre the midpoint, radius half the
  length) is farther from the obstacle than ``required + slack`` is dropped,
  which is exact (signed distances are 1-Lipschitz) and costs one point
  distance per member and obstacle; a first screen of whole modules
  (bounding spheres of their joints) against the obstacles' bounding spheres
  skips even that for far modules.

The paper's rod objective ``sum k_i |O_i - O_{i-1}|^2`` is intrinsic to each
module (a rigid motion keeps the chord's length), so its gradient and
Hessian are block diagonal (:func:`chord_terms`, on either model's points).
"""

from __future__ import annotations

import numpy as np

from vgt import module as mod
from vgt.chain import chain_fk
from vgt.distance import distances, point_distance
from vgt.jacobians import cross_rows
from vgt.module import pose_derivatives
from vgt.planning.physical.chain_model import (
    ChainPoint,
    chain_structure,
    obstacle_bounding_spheres,
)
from vgt.scene import Scene
from vgt.truss import world_joints

__all__ = ["FD_STEP", "ChainModel", "chord_terms"]

#: Relative step of the central differences of a module's Jacobian (times the stroke width).
FD_STEP = 1e-5


def _segment_hessian(kmat, t: float, s: np.ndarray, grad: np.ndarray) -> np.ndarray:
    """Hessian (6, 6) w.r.t. the end points of ``min_t phi(a + t (b - a))``.

    ``kmat`` is the Hessian of ``phi`` at the minimiser, ``t`` its parameter,
    ``s = b - a``, ``grad`` the gradient of ``phi`` there. At an end point
    ``t`` stays put; inside, its variation subtracts ``F_zt F_zt^T / F_tt``.
    """
    w = np.hstack([(1 - t) * np.eye(3), t * np.eye(3)])
    h6 = w.T @ kmat @ w
    ftt = float(s @ kmat @ s)
    if 0.0 < t < 1.0 and ftt > 1e-12 * max(1.0, float(s @ s)) * np.abs(kmat).max():
        fzt = np.concatenate([-grad, grad]) + w.T @ (kmat @ s)
        h6 = h6 - np.outer(fzt, fzt) / ftt
    return h6


class ChainModel:
    """O(n) evaluation of a scene's chain at a configuration (module docstring).

    Parameters
    ----------
    scene : Scene
    obstacles : sequence, optional
        Obstacles to measure (default the scene's).
    """

    def __init__(self, scene: Scene, obstacles=None) -> None:
        self.scene = scene
        self.geom = scene.module
        self.n = scene.n_modules
        self.rho = scene.planner.member_radius
        self.obstacles = tuple(scene.obstacles if obstacles is None else obstacles)
        self.ob_centre, self.ob_radius = obstacle_bounding_spheres(self.obstacles)
        structure = chain_structure(self.n, bool(self.geom.joint_offset > 0))
        self.member_index, self.member_module, self.level, self.local = structure
        self.n_members = len(self.member_index)
        self.n_evaluations = 0
        self._angles: np.ndarray | None = None
        # the compiled model's attributes that the SQP and the search read: this model
        # has no kernels' tuples, no packed obstacles and no self pairs
        self.packed_obstacles: tuple[np.ndarray, np.ndarray] | None = None
        self.kernel_model: tuple | None = None
        self.self_entry: tuple[np.ndarray, np.ndarray, float] | None = None
        self.self_rows = False

    # ------------------------------------------------------------------ evaluation

    def evaluate(
        self, x: np.ndarray, required: float, slack: float, derivatives: bool = True
    ) -> ChainPoint:
        """Everything at ``x``; pairs within ``required + slack`` of contact are measured.

        With ``derivatives=False`` only the values (tip, normal, chords, the
        measured pairs and their clearances) are computed and every Jacobian
        is zero until :meth:`complete` fills them in (a line search's trial
        points need only the merit).

        Raises
        ------
        AssemblyError
            If the actuators cannot be assembled.
        """
        self.n_evaluations += 1
        g, n = self.geom, self.n
        x = np.asarray(x, dtype=float).ravel()
        act = x.reshape(n, 3)
        pose = chain_fk(g, act, initial=self._angles)
        self._angles = pose.angles
        nodes, rots = pose.nodes, pose.rotations
        parent = np.concatenate([np.eye(3)[None], rots[:-1]], axis=0)
        tip = nodes[-1]
        normal = rots[-1][:, 0]
        chords = np.einsum("nji,nj->ni", parent, nodes - np.vstack([np.zeros(3), nodes[:-1]]))
        pairs, clear, points, pga, pgb = self._clearance(pose, required + self.rho + slack)
        n3 = 3 * n
        z3 = np.zeros((3, n3))
        pt = ChainPoint(
            x.copy(),
            nodes,
            tip.copy(),
            z3,
            normal,
            z3.copy(),
            z3.copy(),
            pairs,
            clear - self.rho,
            np.zeros((len(pairs), n3)),
            chords,
            np.zeros((n, 3, 3)),
            pose.angles,
            parent,
            np.zeros((n, 3, 3)),
            pose,
            points,
            pga,
            pgb,
        )
        pt.complete = False
        return self.complete(pt) if derivatives else pt

    def complete(self, pt: ChainPoint) -> ChainPoint:
        """Fill in the Jacobians of a point evaluated without them (no-op if already there)."""
        if pt.complete:
            return pt
        g, n = self.geom, self.n
        pose, parent = pt.pose, pt.parent
        der = pose_derivatives(g, pt.x.reshape(n, 3), pose.angles)
        dg, dh, dtop, om_loc = der.middle, der.offset, der.top, der.omega
        w_pos = parent @ dtop  # (n, 3, 3): column k of module j
        w_rot = parent @ om_loc
        lever = pt.tip - pose.nodes  # (n, 3)
        jt = w_pos + cross_rows(w_rot, lever[:, :, None])
        pt.tip_jacobian = np.moveaxis(jt, 0, 1).reshape(3, 3 * n)
        pt.omega = np.moveaxis(w_rot, 0, 1).reshape(3, 3 * n)
        pt.normal_jacobian = cross_rows(pt.omega, pt.normal[:, None])
        if len(pt.pairs):
            ia, ib = self.member_index[:, 0], self.member_index[:, 1]
            e = pt.pairs[:, 1]
            args = (pose, parent, w_pos, w_rot, dg, dh)
            jac = self._point_rows(pt.points, ia[e], pt.pair_ga, *args)
            jac += self._point_rows(pt.points, ib[e], pt.pair_gb, *args)
            pt.clearance_jacobian = jac
        pt.chord_jacobian, pt.local_omega, pt.dg, pt.dh = dtop, om_loc, dg, dh
        pt.complete = True
        return pt

    def _clearance(self, pose, within: float):
        """Screen, then measure the surviving pairs exactly (distances and gradients)."""
        if not self.obstacles:
            z = np.zeros((0, 3))
            return np.zeros((0, 2), int), np.zeros(0), None, z, z
        points, _ = world_joints(self.geom, pose)
        z = np.zeros((0, 3))
        empty = (np.zeros((0, 2), int), np.zeros(0), points, z, z)
        ia, ib = self.member_index[:, 0], self.member_index[:, 1]
        a, b = points[ia], points[ib]
        mid = 0.5 * (a + b)
        half = 0.5 * np.linalg.norm(b - a, axis=1)
        # modules: bounding sphere of their members, against the obstacles' spheres
        mm = self.member_module
        m_centre = 0.5 * (np.vstack([np.zeros(3), pose.nodes[:-1]]) + pose.nodes)
        m_rad = np.zeros(self.n)
        np.maximum.at(m_rad, mm, np.linalg.norm(mid - m_centre[mm], axis=1) + half)
        gap = (
            np.linalg.norm(self.ob_centre[:, None, :] - m_centre[None], axis=2)
            - self.ob_radius[:, None]
            - m_rad[None]
        )
        near = gap < within  # (k, n)
        sel_pairs, sel_d, sel_ga, sel_gb = [], [], [], []
        for k in np.flatnonzero(near.any(axis=1)):
            cand = np.flatnonzero(near[k][mm])
            ob = self.obstacles[k]
            lower = point_distance(ob, mid[cand])[0] - half[cand]
            cand = cand[lower < within]
            if not cand.size:
                continue
            d, ga, gb = distances((ob,), a[cand], b[cand])
            keep = d[0] < within
            cand = cand[keep]
            sel_pairs.append(np.column_stack([np.full(cand.size, k), cand]))
            sel_d.append(d[0][keep])
            sel_ga.append(ga[0][keep])
            sel_gb.append(gb[0][keep])
        if not sel_pairs:
            return empty
        pairs = np.concatenate(sel_pairs)
        d = np.concatenate(sel_d)
        ga, gb = np.concatenate(sel_ga), np.concatenate(sel_gb)
        return pairs, d, points, ga, gb

    def _point_rows(self, points, idx, grad, pose, parent, w_pos, w_rot, dg, dh) -> np.ndarray:
        """``grad_r . d p_r / d x`` for the joints ``idx`` (r,) with weights ``grad`` (r, 3)."""
        n = self.n
        p = points[idx]  # (r, 3)
        lever = p[:, None, :] - pose.nodes[None, :, :]  # (r, n, 3)
        # grad . (v + w x lever) = grad . v + w . (lever x grad)
        lxg = np.cross(lever, grad[:, None, :])  # (r, n, 3)
        rows = np.einsum("rc,jck->rjk", grad, w_pos) + np.einsum("rjc,jck->rjk", lxg, w_rot)
        rows *= (np.arange(n)[None, :] < self.level[idx][:, None])[:, :, None]
        loc = self.local[idx]
        has = loc >= 0
        if has.any():
            r_has = np.flatnonzero(has)
            i = loc[r_has]
            wl = self._local_world(idx[r_has], i, parent, dg, dh)
            rows[r_has, i] += np.einsum("rc,rck->rk", grad[r_has], wl)
        return rows.reshape(len(idx), 3 * n)

    def _local_world(self, idx, module, parent, dg, dh) -> np.ndarray:
        """World derivative (r, 3, 3) of middle joints ``idx`` w.r.t. their module's actuators."""
        n = self.n
        base = 3 * (n + 1)
        j_node = (idx - base) % (3 * n) % 3
        is_h = idx >= base + 3 * n
        dloc = np.where(is_h[:, None, None], dh[module, j_node], dg[module, j_node])
        return np.einsum("rij,rjk->rik", parent[module], dloc)

    def point_jacobians(self, pt: ChainPoint, idx: np.ndarray) -> np.ndarray:
        """Full Jacobians (r, 3, 3n) of the joints ``idx`` (r,) at ``pt``."""
        n = self.n
        pose = pt.pose
        points = pt.points
        lever = points[idx][:, None, :] - pose.nodes[None, :, :]  # (r, n, 3)
        w_pos = pt.parent @ pt.chord_jacobian
        w_rot = pt.parent @ pt.local_omega
        rigid = w_pos[None] + cross_rows(w_rot[None], lever[:, :, :, None])  # (r, n, 3, 3)
        rigid *= (np.arange(n)[None, :] < self.level[idx][:, None])[:, :, None, None]
        jac = np.moveaxis(rigid, 1, 2).reshape(len(idx), 3, 3 * n)
        loc = self.local[idx]
        for r in np.flatnonzero(loc >= 0):
            i = int(loc[r])
            wl = self._local_world(idx[r : r + 1], np.array([i]), pt.parent, pt.dg, pt.dh)
            jac[r, :, 3 * i : 3 * i + 3] += wl[0]
        return jac

    # ------------------------------------------------------------------ second derivatives

    def local_second(self, pt: ChainPoint) -> tuple[np.ndarray, np.ndarray]:
        """``d^2 Ot_i / dl_a dl_b`` and ``d omega^loc_b / dl_a`` of every module (local frames).

        Central differences of the analytic module Jacobian, step
        :data:`FD_STEP` times the stroke width.

        Returns
        -------
        d2top, domega : array, shape (n, a, 3, b)
        """
        g, n = self.geom, self.n
        h = FD_STEP * (g.actuator_max - g.actuator_min)
        act = pt.x.reshape(n, 3)
        steps = h * np.eye(3)
        lengths = np.concatenate([act[None] + steps[:, None], act[None] - steps[:, None]])
        init = np.broadcast_to(pt.angles, lengths.shape)
        theta = mod.forward(g, lengths, initial=init).angles
        der = pose_derivatives(g, lengths.reshape(-1, 3), theta.reshape(-1, 3))  # (6 n, ...)
        dg, dh, jp, jr = der.middle, der.offset, der.top, der.omega
        d2top = np.moveaxis(((jp[: 3 * n] - jp[3 * n :]) / (2 * h)).reshape(3, n, 3, 3), 0, 1)
        domega = np.moveaxis(((jr[: 3 * n] - jr[3 * n :]) / (2 * h)).reshape(3, n, 3, 3), 0, 1)
        # middle joints: (n, a, node, coord, b)
        pt.d2g = np.moveaxis(((dg[: 3 * n] - dg[3 * n :]) / (2 * h)).reshape(3, n, 3, 3, 3), 0, 1)
        pt.d2h = np.moveaxis(((dh[: 3 * n] - dh[3 * n :]) / (2 * h)).reshape(3, n, 3, 3, 3), 0, 1)
        return d2top, domega

    def weighted_hessian(
        self, pt: ChainPoint, mu_tip: np.ndarray, mu_normal: np.ndarray, second=None, extra=None
    ) -> np.ndarray:
        """Hessian w.r.t. ``x`` of ``mu_tip . tip + mu_normal . n_t + sum mu_r . p_r``, (3n, 3n).

        ``extra`` is None or ``(jacobians (R, 3, 3n), points (R, 3), levels
        (R,), mu (R, 3))`` for joints ``p_r`` carried by the modules below
        their level; their own module's second derivatives (middle joints)
        are added by :meth:`clearance_terms`, not here.

        With ``F`` each weighted function and ``J_F`` its Jacobian, the
        blocks ``i < j`` are ``omega_i . (J_F,j x mu_F)`` summed over ``F``,
        and the blocks of one module ``j`` (below each point's level) are
        ``mu . [R d2Ot + (R d omega_b/dl_a) x l + omega_b x (omega_a x l)]``,
        ``l = p - O_j`` (the direction ``n_t`` for the normal, without the
        ``d2Ot`` term), aggregated per module.
        """
        n = self.n
        d2top, domega = self.local_second(pt) if second is None else second
        terms = []  # (jac, lever (n, 3), mask (n,), mu, is_point)
        everyone = np.ones(n, dtype=bool)
        if np.any(mu_tip):
            terms.append((pt.tip_jacobian, pt.tip - pt.nodes, everyone, mu_tip, True))
        if np.any(mu_normal):
            lever = np.broadcast_to(pt.normal, (n, 3))
            terms.append((pt.normal_jacobian, lever, everyone, mu_normal, False))
        hess = np.zeros((3 * n, 3 * n))
        if not terms and extra is None:
            return hess
        c = np.zeros((3, 3 * n))
        m_d2 = np.zeros((n, 3))
        q = np.zeros((n, 3))
        mm = np.zeros((n, 3, 3))
        if extra is not None:
            jac, point, level, mu = extra  # (R, 3, 3n), (R, 3), (R,), (R, 3)
            c += np.cross(np.swapaxes(jac, 1, 2), mu[:, None, :]).sum(axis=0).T
            mask = (np.arange(n)[None, :] < level[:, None]).astype(float)  # (R, n)
            lever = point[:, None, :] - pt.nodes[None]  # (R, n, 3)
            m_d2 += mask.T @ mu
            q += np.einsum("rn,rnc->nc", mask, np.cross(lever, mu[:, None, :]))
            mm += np.einsum("rn,ri,rnj->nij", mask, mu, lever)
        for jac, lever, mask, mu, is_point in terms:
            c += np.cross(jac.T, mu).T
            mk = mask[:, None]
            if is_point:
                m_d2 += mk * mu
            q += mk * np.cross(lever, mu)
            mm += mask[:, None, None] * (mu[None, :, None] * lever[:, None, :])
        full = pt.omega.T @ c  # row (i, a), column (j, b)
        blk = np.repeat(np.arange(n), 3)
        upper = np.where(blk[:, None] < blk[None, :], full, 0.0)
        hess = upper + upper.T
        w_d2 = np.einsum("nij,najb->naib", pt.parent, d2top)  # (n, a, 3, b)
        w_dom = np.einsum("nij,najb->naib", pt.parent, domega)
        om = np.moveaxis(pt.omega.reshape(3, n, 3), 1, 0)  # (n, 3, k)
        s_tr = np.einsum("nii->n", mm)
        blocks = (
            np.einsum("naib,ni->nab", w_d2, m_d2)
            + np.einsum("naib,ni->nab", w_dom, q)
            + np.einsum("nia,nij,njb->nab", om, mm, om)
            - s_tr[:, None, None] * np.einsum("nia,nib->nab", om, om)
        )
        for i in range(n):
            sl = slice(3 * i, 3 * i + 3)
            hess[sl, sl] += blocks[i]
        return 0.5 * (hess + hess.T)

    def clearance_terms(self, pt: ChainPoint, weights: np.ndarray):
        """Curvature of ``sum_e w_e d_e`` over the measured pairs, as Hessian parts.

        Returns
        -------
        extra : tuple or None
            Chain terms for :meth:`weighted_hessian`: both end points of each
            pair (Jacobians, points, levels) with ``w_e`` times their
            distance gradient.
        world : array, shape (3n, 3n)
            ``sum_e w_e J_c^T K_e J_c``: ``K_e`` the Hessian of the obstacle's
            point distance at the closest point ``c = a + t (b - a)`` (central
            differences of its gradient), ``J_c`` that point's Jacobian with
            ``t`` held fixed.
        """
        n3 = 3 * self.n
        world = np.zeros((n3, n3))
        scale = float(np.abs(weights).max(initial=0.0))
        sel = np.flatnonzero(np.abs(weights) > 1e-9 * scale) if scale > 0 else np.zeros(0, int)
        if not sel.size:
            return None, world
        e = pt.pairs[sel, 1]
        ia, ib = self.member_index[e, 0], self.member_index[e, 1]
        idx = np.concatenate([ia, ib])
        jab = self.point_jacobians(pt, idx)
        ja, jb = jab[: sel.size], jab[sel.size :]
        ga, gb = pt.pair_ga[sel], pt.pair_gb[sel]
        na, nb = np.linalg.norm(ga, axis=1), np.linalg.norm(gb, axis=1)
        t = np.where(na + nb > 0, nb / np.where(na + nb > 0, na + nb, 1.0), 0.5)
        a, b = pt.points[ia], pt.points[ib]
        c = a + t[:, None] * (b - a)
        h = 1e-4 * self.geom.batten
        if pt.d2g is None:
            self.local_second(pt)
        w = weights[sel]
        mus = np.concatenate([w[:, None] * ga, w[:, None] * gb])
        extra = (jab, pt.points[idx], self.level[idx], mus)
        for r in range(len(idx)):
            self._own_block(world, pt, int(idx[r]), mus[r])
        kmat = np.empty((sel.size, 3, 3))
        steps = h * np.concatenate([np.eye(3), -np.eye(3)])
        obs_of = pt.pairs[sel, 0]
        for k in np.unique(obs_of):
            rows = np.flatnonzero(obs_of == k)
            probe = c[rows][:, None, :] + steps[None]  # (r, 6, 3)
            grad = point_distance(self.obstacles[k], probe.reshape(-1, 3))[1].reshape(-1, 6, 3)
            km = np.swapaxes(grad[:, :3] - grad[:, 3:], 1, 2) / (2 * h)
            kmat[rows] = 0.5 * (km + np.swapaxes(km, 1, 2))
        h6 = np.stack(
            [_segment_hessian(kmat[r], t[r], b[r] - a[r], ga[r] + gb[r]) for r in range(sel.size)]
        )
        jz = np.concatenate([ja, jb], axis=1)  # (r, 6, 3n)
        world += np.einsum("rik,rij,rjl->kl", jz, w[:, None, None] * h6, jz, optimize=True)
        return extra, world

    def lagrangian_curvature(
        self, pt: ChainPoint, mu_tip: np.ndarray, mu_normal: np.ndarray, second, weights
    ) -> np.ndarray:
        """Hessian (3n, 3n) w.r.t. ``x`` of ``mu_tip . tip + mu_normal . n_t + sum_e w_e d_e``.

        :meth:`weighted_hessian` with the chain terms of :meth:`clearance_terms`,
        plus its world part (``weights`` (r,) over the measured pairs).
        """
        extra, world = self.clearance_terms(pt, weights)
        return self.weighted_hessian(pt, mu_tip, mu_normal, second, extra) + world

    def _own_block(self, hess, pt: ChainPoint, idx: int, mu: np.ndarray) -> None:
        """Add ``mu . d^2 p / dl_m^2`` of a middle joint w.r.t. its own module ``m``."""
        m = int(self.local[idx])
        if m < 0:
            return
        n = self.n
        node = (idx - 3 * (n + 1)) % (3 * n) % 3
        d2 = pt.d2h if idx >= 3 * (n + 1) + 3 * n else pt.d2g
        loc = d2[m, :, node]  # (a, coord, b)
        blk = np.einsum("c,cd,adb->ab", mu, pt.parent[m], loc)
        sl = slice(3 * m, 3 * m + 3)
        hess[sl, sl] += 0.5 * (blk + blk.T)

    def chord_terms(self, pt: ChainPoint, weights: np.ndarray, second=None):
        """:func:`chord_terms` of ``pt``."""
        return chord_terms(pt, weights, second)


def chord_terms(pt: ChainPoint, weights: np.ndarray, second=None):
    """``sum_i k_i |Ot_i|^2``, its gradient (3n,) and Hessian (3n, 3n), block diagonal.

    ``pt`` a point of either model; the Hessian is None unless ``second``
    (``local_second`` of its model) is given.
    """
    n = len(pt.chords)
    k = np.asarray(weights, dtype=float) * np.ones(n)
    val = float(np.sum(k * np.sum(pt.chords**2, axis=1)))
    grad = (2.0 * k[:, None] * np.einsum("nc,nck->nk", pt.chords, pt.chord_jacobian)).ravel()
    if second is None:
        return val, grad, None
    d2top = second[0]
    hess = np.zeros((3 * n, 3 * n))
    gn = np.einsum("nca,ncb->nab", pt.chord_jacobian, pt.chord_jacobian)
    curv = np.einsum("nc,nacb->nab", pt.chords, d2top)
    blocks = 2.0 * k[:, None, None] * (gn + curv)
    for i in range(n):
        s = slice(3 * i, 3 * i + 3)
        hess[s, s] = 0.5 * (blocks[i] + blocks[i].T)
    return val, grad, hess
