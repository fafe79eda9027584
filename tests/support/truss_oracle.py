"""An independent truss oracle: a chain of VGT modules solved from member lengths alone.

This helper is imported by the tests; it is not a test file. It deliberately
uses none of the library's kinematics (no mirror property, no closure
equations, nothing from ``vgt.module`` or ``vgt.chain``). Each module is a pin-
jointed truss whose bottom triangle is known; its 18 unknown coordinates (the
three middle nodes ``G_1..G_3`` and the three top vertices ``T_1..T_3``) are
found by Newton's method on the 18 member-length equations:

* 6 bottom longerons ``|G_i - V_a| = l`` for the two ends ``a`` of side ``i``
  (every ``a != i``: vertex ``V_i`` is opposite side ``i``);
* 3 actuators ``|G_2 - G_1| = l1``, ``|G_3 - G_2| = l2``, ``|G_1 - G_3| = l3``;
* 6 top longerons ``|T_a - G'_i| = l`` for ``a != i``, where
  ``G'_i = G_i + s U`` is the top-half joint, offset by the joint offset ``s``
  along the unit normal ``U = (G2-G1) x (G3-G1) / |...|`` of the middle triangle;
* 3 top battens ``|T_a - T_b| = l0``.

The Jacobian is taken by central differences (fine for an oracle: the residual
itself is evaluated exactly, so Newton still drives it to rounding level). The
start is the nominal straight module transported onto the current bottom
triangle, and the actuator lengths are moved from the nominal ones to the
requested ones in a few continuation steps, so Newton stays on the assembly
branch (each middle node outside the side it turns about, the top triangle
beyond the middle plane); the solution is checked for both.

The top triangle of module ``i`` is the bottom triangle of module ``i + 1``,
with the same vertex labels. World frame = module 1's local frame: bottom
vertices ``V_a = -2 M_a`` with ``M1 = (0, -r, 0)``, ``M2 = (0, r/2, -l0/4)``,
``M3 = (0, r/2, l0/4)``, ``r = l0 / (2 sqrt 3)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["Members", "TrussSolution", "TrussSolveError", "local_vertices", "solve_truss_chain"]

# (i, a): bottom / top longeron from middle node i to vertex a, a != i
_LONGERON_PAIRS = np.array([(i, a) for i in range(3) for a in range(3) if a != i])
# (i, j): actuator k joins G_i and G_j; top batten k joins T_i and T_j
_RING = np.array([(0, 1), (1, 2), (2, 0)])


class TrussSolveError(RuntimeError):
    """Newton did not converge, or converged off the assembly branch."""


class Members(NamedTuple):
    """All members of a solved chain.

    segments : array, shape (k, 2, 3)
        End points of each member, world frame.
    kinds : list of str, length k
        ``"bottom_batten"`` (module 0 only), ``"bottom_longeron"``, ``"actuator"``,
        ``"offset"`` (the rigid link ``G_i -> G'_i`` across the middle plane),
        ``"top_longeron"``, ``"top_batten"``.
    modules : array of int, shape (k,)
        0-based module index of each member.
    """

    segments: np.ndarray
    kinds: list[str]
    modules: np.ndarray


@dataclass(frozen=True)
class TrussSolution:
    """A chain of modules solved from member lengths.

    All arrays are in the world frame (module 1's local frame). Vertex and node
    index ``a`` follows the labels of docs/conventions.md (vertex ``a`` opposite side ``a``).

    Attributes
    ----------
    nodes : array, shape (n, 3)
        Top-triangle centres ``O_1..O_n``.
    rotations : array, shape (n, 3, 3)
        Top frames ``R_1..R_n`` (local -> world), fitted to each top triangle.
    middle : array, shape (n, 3, 3)
        Bottom-half middle joints ``G_i`` (``middle[m, i]``).
    middle_top : array, shape (n, 3, 3)
        Top-half middle joints ``G'_i = G_i + s U``.
    top : array, shape (n, 3, 3)
        Top vertices ``T_a``.
    bottom : array, shape (n, 3, 3)
        Bottom vertices of each module (``bottom[m] == top[m - 1]``).
    residual : float
        Largest absolute member-length error over the chain.
    batten, longeron, joint_offset : float
        The geometry solved for.
    actuators : array, shape (n, 3)
        The actuator lengths solved for.
    """

    nodes: np.ndarray
    rotations: np.ndarray
    middle: np.ndarray
    middle_top: np.ndarray
    top: np.ndarray
    bottom: np.ndarray
    residual: float
    batten: float
    longeron: float
    joint_offset: float
    actuators: np.ndarray

    def members(self) -> Members:
        """Return every member as a segment with a kind label.

        The bottom battens are listed for module 0 only: every other module's
        bottom triangle is the previous module's top triangle, whose battens are
        already listed as ``"top_batten"``. Per module: 6 bottom longerons,
        3 actuators, 3 offset links, 6 top longerons, 3 top battens (21), plus
        3 bottom battens for module 0; ``21 n + 3`` in all.
        """
        segs, kinds, mods = [], [], []

        def add(p, q, kind, m):
            segs.append((p, q))
            kinds.append(kind)
            mods.append(m)

        for m in range(len(self.nodes)):
            V, G, Gp, T = self.bottom[m], self.middle[m], self.middle_top[m], self.top[m]
            if m == 0:
                for i, j in _RING:
                    add(V[i], V[j], "bottom_batten", m)
            for i, a in _LONGERON_PAIRS:
                add(G[i], V[a], "bottom_longeron", m)
            for i, j in _RING:
                add(G[i], G[j], "actuator", m)
            for i in range(3):
                add(G[i], Gp[i], "offset", m)
            for i, a in _LONGERON_PAIRS:
                add(Gp[i], T[a], "top_longeron", m)
            for i, j in _RING:
                add(T[i], T[j], "top_batten", m)
        return Members(np.array(segs, dtype=float), kinds, np.array(mods, dtype=int))

    def member_length_errors(self) -> np.ndarray:
        """Return ``|length - nominal|`` for every member of :meth:`members`, shape (k,)."""
        mem = self.members()
        lengths = np.linalg.norm(mem.segments[:, 1] - mem.segments[:, 0], axis=-1)
        nominal = np.empty_like(lengths)
        act_index = {}
        for idx, (kind, m) in enumerate(zip(mem.kinds, mem.modules, strict=True)):
            if kind in ("bottom_batten", "top_batten"):
                nominal[idx] = self.batten
            elif kind in ("bottom_longeron", "top_longeron"):
                nominal[idx] = self.longeron
            elif kind == "offset":
                nominal[idx] = self.joint_offset
            else:
                k = act_index.get(m, 0)
                nominal[idx] = self.actuators[m, k]
                act_index[m] = k + 1
        return np.abs(lengths - nominal)


def local_vertices(batten: float) -> np.ndarray:
    """Bottom-triangle vertices in a module's local frame, ``V_a = -2 M_a``, shape (3, 3)."""
    r = batten / (2.0 * math.sqrt(3.0))
    mid = np.array([[0.0, -r, 0.0], [0.0, r / 2, -batten / 4], [0.0, r / 2, batten / 4]])
    return -2.0 * mid


def _kabsch(local: np.ndarray, world: np.ndarray) -> np.ndarray:
    """Rotation ``R`` minimising ``sum |R p_a - q_a|^2`` (both point sets centred)."""
    H = local.T @ world
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    return Vt.T @ np.diag([1.0, 1.0, d]) @ U.T


def _residual(x: np.ndarray, V: np.ndarray, l0, lon, s, act) -> np.ndarray:
    """Member-length errors of one module, batched: x (..., 18) -> (..., 18)."""
    G = x[..., :9].reshape(*x.shape[:-1], 3, 3)
    T = x[..., 9:].reshape(*x.shape[:-1], 3, 3)
    i, a = _LONGERON_PAIRS[:, 0], _LONGERON_PAIRS[:, 1]
    ri, rj = _RING[:, 0], _RING[:, 1]
    bottom_long = np.linalg.norm(G[..., i, :] - V[a], axis=-1) - lon
    acts = np.linalg.norm(G[..., rj, :] - G[..., ri, :], axis=-1) - act
    n = np.cross(G[..., 1, :] - G[..., 0, :], G[..., 2, :] - G[..., 0, :])
    U = n / np.linalg.norm(n, axis=-1, keepdims=True)
    Gp = G + s * U[..., None, :]
    top_long = np.linalg.norm(T[..., a, :] - Gp[..., i, :], axis=-1) - lon
    top_bat = np.linalg.norm(T[..., rj, :] - T[..., ri, :], axis=-1) - l0
    return np.concatenate([bottom_long, acts, top_long, top_bat], axis=-1)


def _newton(x, V, l0, lon, s, act, tol, max_iter=60):
    """Damped Newton on the 18 length equations; stops at ``tol`` or when stalled."""
    h = 1e-6 * l0
    E = np.eye(18) * h
    F = _residual(x, V, l0, lon, s, act)
    for _ in range(max_iter):
        norm0 = np.max(np.abs(F))
        if norm0 <= tol:
            break
        Fp = _residual(x + E, V, l0, lon, s, act)
        Fm = _residual(x - E, V, l0, lon, s, act)
        J = ((Fp - Fm) / (2 * h)).T  # J[eq, var]
        dx = np.linalg.solve(J, -F)
        # backtracking on the residual keeps Newton on the branch it starts on
        step = 1.0
        while step >= 1e-3:
            xn = x + step * dx
            Fn = _residual(xn, V, l0, lon, s, act)
            if np.all(np.isfinite(Fn)) and np.max(np.abs(Fn)) < norm0:
                break
            step *= 0.5
        else:
            break  # stalled (at rounding level, or lost): the caller checks the residual
        x, F = xn, Fn
    return x, F


def solve_truss_chain(batten, longeron, joint_offset, actuators) -> TrussSolution:
    """Solve a chain of modules from its member lengths.

    Parameters
    ----------
    batten, longeron, joint_offset : float
        ``l0``, ``l``, ``s`` of every module.
    actuators : array, shape (n, 3)
        ``(l1, l2, l3)`` of each module.

    Returns
    -------
    TrussSolution
        Node positions, fitted top frames and all joint positions, world frame.

    Raises
    ------
    TrussSolveError
        If Newton fails to reach a relative length error of ``1e-10`` or ends
        off the assembly branch.
    """
    l0, lon, s = float(batten), float(longeron), float(joint_offset)
    act = np.atleast_2d(np.asarray(actuators, dtype=float))
    n = act.shape[0]
    Vloc = local_vertices(l0)
    r = l0 / (2.0 * math.sqrt(3.0))
    Mloc = -Vloc / 2
    # nominal straight module: an inverted equilateral middle triangle of
    # circumradius rho (side rho*sqrt(3)), at height h, and its mirror image
    rho = 2.0 * r if lon * lon > 1.1 * (4 * r * r) else r
    h = math.sqrt(lon * lon - (rho * rho + 4 * r * r - 2 * rho * r))
    G_loc = np.array([h, 0.0, 0.0]) + rho * Mloc / r
    T_loc = Vloc + np.array([2 * h + s, 0.0, 0.0])
    act_nominal = np.full(3, rho * math.sqrt(3.0))
    tol = 1e-14 * max(l0, lon)

    bottom = Vloc.copy()
    out = {k: [] for k in ("nodes", "rotations", "middle", "middle_top", "top", "bottom")}
    worst = 0.0
    for m in range(n):
        c = bottom.mean(axis=0)
        Rb = _kabsch(Vloc, bottom - c)
        x = np.concatenate([(c + G_loc @ Rb.T).ravel(), (c + T_loc @ Rb.T).ravel()])
        steps = max(1, math.ceil(np.max(np.abs(act[m] - act_nominal)) / (0.05 * l0)))
        for k in range(1, steps + 1):
            target = act_nominal + (act[m] - act_nominal) * (k / steps)
            x, F = _newton(x, bottom, l0, lon, s, target, tol)
        err = float(np.max(np.abs(F)))
        if not err <= 1e-10 * max(l0, lon):
            raise TrussSolveError(f"module {m}: Newton stalled at length error {err:.3g}")
        G = x[:9].reshape(3, 3)
        T = x[9:].reshape(3, 3)
        nvec = np.cross(G[1] - G[0], G[2] - G[0])
        U = nvec / np.linalg.norm(nvec)
        Gp = G + s * U
        ct = T.mean(axis=0)
        Rt = _kabsch(Vloc, T - ct)
        # assembly-branch checks, in the bottom frame of this module
        n0 = Rb[:, 0]
        for i in range(3):
            Mi = c + Rb @ Mloc[i]
            ei = -(Rb @ Mloc[i]) / r
            if not ((G[i] - Mi) @ ei < 0 and (G[i] - c) @ n0 > 0):
                raise TrussSolveError(f"module {m}: middle node {i} is off the assembly branch")
        if not (ct - G[0]) @ U > 0 or not U @ n0 > 0:
            raise TrussSolveError(f"module {m}: top triangle folded back")
        worst = max(worst, err)
        for key, val in (
            ("nodes", ct),
            ("rotations", Rt),
            ("middle", G),
            ("middle_top", Gp),
            ("top", T),
            ("bottom", bottom),
        ):
            out[key].append(val)
        bottom = T.copy()
    return TrussSolution(
        **{k: np.array(v) for k, v in out.items()},
        residual=worst,
        batten=l0,
        longeron=lon,
        joint_offset=s,
        actuators=act.copy(),
    )
