r"""Loads on the truss: actuator forces, member forces, tip compliance and deflection.

A wrench ``w = (F, M)`` acts on the end plate, ``M`` about the tip ``O_n``,
both in the world frame (``docs/loads.md``). Every passive member is rigid;
each actuator is an axial spring of stiffness ``k`` (``[loads]
actuator_stiffness``). Forces are axial, **tension positive**.

- **Actuator forces** by virtual work: a virtual change ``dl`` of the
  actuators moves the end plate by the twist ``J dl`` (the chain Jacobian,
  rows ``v`` then ``omega``); the rigid members do no work and an actuator in
  tension ``f`` takes ``-f dl``, so ``w . J dl = f . dl`` for every ``dl``:

  .. math::
      f = J^T w.

- **Member forces** from the equilibrium of the truss's joints, module by
  module from the tip down. Module ``i``'s own joints are ``G_j``, ``H_j`` and
  its top vertices ``T_a`` (9 joints, 27 equations); its unknowns are its 18
  bars (6 bottom longerons, 3 actuators, 6 top longerons, 3 top battens) and
  the force ``p_j`` of each middle link on its top-half joint ``H_j`` (3 x 3).
  The link keeps ``H_j = G_j + s U`` (``U`` the middle plane's normal): its
  axial force is the offset link's member force, its part across ``U`` is
  carried by the middle joint, and through ``U(G)`` it loads the ``G``'s too.
  27 unknowns, 27 equations: each module is statically determinate (with
  ``s = 0`` the link is the coincidence ``H_j = G_j`` and Maxwell's count is
  ``3 x 6 - 18 = 0`` on the joints ``G_j``, ``T_a``). The loads on the top
  vertices are the end plate's share of ``w`` (:func:`plate_forces`) for the
  last module, the pull of module ``i + 1``'s bottom longerons for the others.
  The base triangle is held at its three joints: its battens carry nothing.
- **Compliance** ``C = J K^{-1} J^T = J J^T / k`` (6, 6), rows ``v`` then
  ``omega``, and the **deflection** ``C w`` (6,), the tip's twist when each
  actuator yields by ``f / k``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from ._checks import check_array
from .chain import chain_fk, chain_jacobian
from .errors import InputError
from .module import cross3
from .scene import Scene
from .truss import member_table, world_joints

__all__ = [
    "FORCE_TOL",
    "StaticsResult",
    "actuator_forces",
    "force_margin",
    "load_response",
    "plate_forces",
    "statics",
]

#: Relative tolerance (times ``actuator_force_max``) of the force limit's check.
FORCE_TOL = 1e-6


@dataclass(frozen=True)
class StaticsResult:
    """The statics of configurations under one end-plate load (:func:`statics`).

    Shapes are those of one configuration; a batch has its leading axes
    ``...`` in front of each.

    Attributes
    ----------
    actuator_forces : array, shape (n, 3)
        Axial force of every actuator, tension positive (force unit),
        ``J^T w``.
    member_forces : array, shape (m,)
        Axial force of every member, tension positive, in the order of
        :func:`vgt.truss.member_table` (the base battens, held at the ground,
        carry 0). NaN for a configuration whose equilibrium is singular.
    link_forces : array, shape (n, 3, 3)
        Force of each middle link (module, joint ``j``) on its top-half joint
        ``H_j``, world frame: its component along ``-U`` is the offset link's
        tension; with ``s = 0`` the force passed between the coincident joints.
    plate_forces : array, shape (3, 3)
        The load's share on each joint ``T_{n,a}`` of the end plate
        (:func:`plate_forces`).
    wrench : array, shape (6,)
        ``(force, moment)``, world frame, moment about the tip.
    compliance : array, shape (6, 6) or None
        ``J K^-1 J^T``, rows and columns ``v`` then ``omega`` (length per force,
        rad per force-length, ...); None without ``actuator_stiffness``.
    deflection : array, shape (6,) or None
        ``compliance @ wrench``: tip displacement, then rotation vector (rad).
    """

    actuator_forces: np.ndarray
    member_forces: np.ndarray
    link_forces: np.ndarray
    plate_forces: np.ndarray
    wrench: np.ndarray
    compliance: np.ndarray | None
    deflection: np.ndarray | None


def _vector(value: ArrayLike | None, default: np.ndarray, name: str) -> np.ndarray:
    if value is None:
        return np.asarray(default, dtype=float)
    arr = check_array(value, name)
    if arr.shape != (3,):
        raise InputError(name, f"array of shape {arr.shape}", "expected 3 numbers")
    return arr


def _inputs(
    scene: Scene, actuators: ArrayLike, force: ArrayLike | None, moment: ArrayLike | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The checked actuators (..., n, 3), force (3,) and moment (3,) (the scene's by default)."""
    act = check_array(actuators, "actuators", (3,))
    n = scene.n_modules
    if act.ndim < 2 or act.shape[-2] != n:
        raise InputError("actuators", f"array of shape {act.shape}", f"expected (..., {n}, 3)")
    loads = scene.loads
    f_ext = _vector(force, np.zeros(3) if loads is None else loads.tip_force, "force")
    m_ext = _vector(moment, np.zeros(3) if loads is None else loads.tip_moment, "moment")
    return act, f_ext, m_ext


def statics(
    scene: Scene,
    actuators: ArrayLike,
    force: ArrayLike | None = None,
    moment: ArrayLike | None = None,
) -> StaticsResult:
    """Actuator and member forces, tip compliance and deflection under an end-plate load.

    Parameters
    ----------
    scene : Scene
        Its ``[loads]`` give the default load and the actuator stiffness.
    actuators : array, shape (n, 3) or (..., n, 3)
        Actuator lengths of one configuration, or of a batch of them.
    force : array, shape (3,), optional
        Force on the end plate, world frame (force unit); default
        ``scene.loads.tip_force`` (zero without ``[loads]``).
    moment : array, shape (3,), optional
        Moment on the end plate about the tip ``O_n``, world frame (force x
        length); default ``scene.loads.tip_moment``.

    Returns
    -------
    StaticsResult
        With the batch axes of ``actuators`` in front of every array.

    Raises
    ------
    InputError
        For actuators not of shape ``(..., n, 3)`` or not finite, or a force
        or moment that is not 3 finite numbers.
    AssemblyError
        If a configuration cannot be assembled.
    """
    act, f_ext, m_ext = _inputs(scene, actuators, force, moment)
    wrench = np.concatenate([f_ext, m_ext])
    geom, n = scene.module, scene.n_modules
    pose = chain_fk(geom, act)
    jac = chain_jacobian(geom, act, pose)  # (..., 6, 3n)
    forces = transpose_forces(jac, wrench).reshape(act.shape)
    points, _ = world_joints(geom, pose)
    plate = plate_forces(points[..., 3 * n : 3 * n + 3, :], pose.nodes[..., -1, :], f_ext, m_ext)
    members, links = _member_forces(scene, points, plate)
    compliance, deflection = _compliance(scene, jac, wrench)
    return StaticsResult(forces, members, links, plate, wrench, compliance, deflection)


def _compliance(
    scene: Scene, jac: np.ndarray, wrench: np.ndarray
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``C = J K^-1 J^T`` (..., 6, 6) and the deflection ``C w`` (..., 6); None, None without k."""
    loads = scene.loads
    if loads is None or loads.actuator_stiffness is None:
        return None, None
    compliance = np.einsum("...ik,...jk->...ij", jac, jac) / loads.actuator_stiffness
    return compliance, compliance @ wrench


def load_response(scene: Scene, actuators: ArrayLike) -> tuple[np.ndarray, np.ndarray | None]:
    """The actuator forces and the tip deflection of :func:`statics`, without the members.

    Under the scene's ``[loads]`` (for maps: one chain Jacobian per
    configuration, no joint equilibrium).

    Parameters
    ----------
    scene : Scene
    actuators : array, shape (..., n, 3)

    Returns
    -------
    forces : array, shape (..., n, 3)
        ``J^T w``, tension positive (force unit).
    deflection : array, shape (..., 6) or None
        ``J K^-1 J^T w``: tip displacement, then rotation vector; None without
        ``actuator_stiffness``.
    """
    act, f_ext, m_ext = _inputs(scene, actuators, None, None)
    wrench = np.concatenate([f_ext, m_ext])
    jac = chain_jacobian(scene.module, act)
    return transpose_forces(jac, wrench).reshape(act.shape), _compliance(scene, jac, wrench)[1]


def transpose_forces(jac: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """Actuator forces ``J^T w`` (virtual work, tension positive), shape (..., 3n).

    Parameters
    ----------
    jac : array, shape (..., 6, 3n)
        The chain Jacobian, rows ``v`` then ``omega`` (:func:`vgt.chain.chain_jacobian`).
    wrench : array, shape (6,)
        ``(force, moment)`` on the end plate, moment about the tip, world frame.
    """
    return np.einsum("...ij,i->...j", jac, wrench)


def actuator_forces(
    scene: Scene,
    actuators: ArrayLike,
    force: ArrayLike | None = None,
    moment: ArrayLike | None = None,
) -> np.ndarray:
    """The actuator forces of :func:`statics` alone (no member forces, no compliance).

    Parameters
    ----------
    scene, actuators, force, moment
        As :func:`statics`.

    Returns
    -------
    array, shape (..., n, 3)
        ``J^T w``, axial, tension positive (force unit).
    """
    act, f_ext, m_ext = _inputs(scene, actuators, force, moment)
    jac = chain_jacobian(scene.module, act)
    return transpose_forces(jac, np.concatenate([f_ext, m_ext])).reshape(act.shape)


def force_margin(scene: Scene, forces: np.ndarray) -> tuple[float, int]:
    """The least ``actuator_force_max - |f|`` over the actuators, and which (flat index).

    Parameters
    ----------
    scene : Scene
        With ``[loads] actuator_force_max``.
    forces : array, shape (n, 3)
        Actuator forces (:func:`actuator_forces`).

    Returns
    -------
    margin : float
        Negative when an actuator is overloaded (force unit).
    worst : int
        ``3 i + k`` of the actuator with the least margin.
    """
    if scene.loads is None or scene.loads.actuator_force_max is None:
        raise InputError("scene", "no [loads] actuator_force_max", "a force limit is needed")
    margin = scene.loads.actuator_force_max - np.abs(np.asarray(forces, dtype=float)).ravel()
    worst = int(np.argmin(margin))
    return float(margin[worst]), worst


def plate_forces(
    vertices: np.ndarray, centre: np.ndarray, force: np.ndarray, moment: np.ndarray
) -> np.ndarray:
    r"""The end plate's load shared by its three joints: the least-norm equivalent forces.

    The joint forces ``f_a`` with ``sum f_a = F`` and ``sum r_a x f_a = M``
    (``r_a = T_a - O``, ``sum r_a = 0`` for the triangle's centre ``O``) of
    least ``sum |f_a|^2``:

    .. math::
        f_a = F / 3 + (S^{-1} M) \times r_a, \qquad
        S = \sum_a (|r_a|^2 I - r_a r_a^T).

    Parameters
    ----------
    vertices : array, shape (..., 3, 3)
        The plate's joints ``T_a`` (rows), world frame.
    centre : array, shape (..., 3)
        Its centre ``O`` (the tip), about which ``moment`` acts.
    force, moment : array, shape (3,)
        The wrench on the plate.

    Returns
    -------
    array, shape (..., 3, 3)
        ``f_a`` (rows), world frame.
    """
    r = vertices - centre[..., None, :]
    radii = np.einsum("...ai,...ai->...", r, r)[..., None, None]
    s = radii * np.eye(3) - np.einsum("...ai,...aj->...ij", r, r)
    twist = np.linalg.solve(s, np.broadcast_to(moment, s.shape[:-1])[..., None])[..., 0]
    return force / 3.0 + cross3(twist[..., None, :], r)


def _skew(v: np.ndarray) -> np.ndarray:
    """``[v]_x`` (..., 3, 3) of vectors (..., 3): ``[v]_x y = v x y``."""
    out = np.zeros((*v.shape, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


@dataclass(frozen=True, eq=False)
class _Structure:
    """Which joints each module's equilibrium unknowns act on (per ``(n, with_offset)``).

    ``bars`` (n, 18): member indices of each module's bars (no offset links), in
    member order (the 6 bottom longerons first); ``ends`` (n, 18, 2): their end
    joints; ``local`` (n, 18, 2): each end's index among the module's own
    joints (G_1..3, H_1..3, T_1..3), -1 for a bottom vertex; ``offsets`` (n, 3)
    the offset links' member indices (empty without them); ``middle`` (n, 3) the
    joints ``G_j``; ``vertex`` (3, 6) whether bottom longeron ``v`` ends at the
    module's bottom vertex ``a`` (1.0 or 0.0).
    """

    bars: np.ndarray
    ends: np.ndarray
    local: np.ndarray
    offsets: np.ndarray
    middle: np.ndarray
    vertex: np.ndarray


@lru_cache(maxsize=64)
def _structure(n: int, with_offset: bool) -> _Structure:
    table = member_table(n, with_offset)
    per = 21 if with_offset else 18
    rows = 3 + per * np.arange(n)[:, None] + np.arange(per)[None, :]
    is_bar = table.kind[rows[0]] != "offset"  # the same pattern in every module
    bars, offsets = rows[:, is_bar], rows[:, ~is_bar]
    ends = table.ends[bars]
    g0, h0 = 3 * (n + 1), 3 * (n + 1) + 3 * n
    local = np.full(ends.shape, -1)
    for i in range(n):
        own = [g0 + 3 * i + j for j in range(3)] + [h0 + 3 * i + j for j in range(3)]
        own += [3 * (i + 1) + a for a in range(3)]
        for k, joint in enumerate(own):
            local[i][ends[i] == joint] = k
    middle = g0 + 3 * np.arange(n)[:, None] + np.arange(3)[None, :]
    # module 0's bottom vertices are joints 0..2: which bottom longeron ends at which
    vertex = (ends[0, :6, 1][None, :] == np.arange(3)[:, None]).astype(float)
    return _Structure(bars, ends, local, offsets, middle, vertex)


def _member_forces(
    scene: Scene, points: np.ndarray, plate: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Member forces (..., m) and link forces (..., n, 3, 3) from the joints' equilibrium.

    Every module's 27 x 27 equilibrium matrix depends on the geometry alone, so
    all are built and solved at once; the loads then pass down the chain,
    module by module (module docstring).
    """
    n = scene.n_modules
    batch = points.shape[:-2]
    pts = points.reshape(-1, *points.shape[-2:])
    plates = plate.reshape(-1, 3, 3)
    step = max(1, _CHUNK // n)  # configurations per chunk: bounded memory for long chains
    parts = [
        _chunk_forces(scene, pts[k : k + step], plates[k : k + step])
        for k in range(0, pts.shape[0], step)
    ]
    members = np.concatenate([p[0] for p in parts])
    links = np.concatenate([p[1] for p in parts])
    return members.reshape(*batch, -1), links.reshape(*batch, n, 3, 3)


#: Modules solved at once by :func:`_member_forces` (its matrices take 6 kB each).
_CHUNK = 2048


def _chunk_forces(
    scene: Scene, pts: np.ndarray, plate: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_member_forces` of configurations (b, J, 3) with plate loads (b, 3, 3)."""
    geom, n = scene.module, scene.n_modules
    s = geom.joint_offset
    st = _structure(n, s > 0)
    b = pts.shape[0]
    # columns 0..17: the bars; a tension pulls each end towards the other
    d = pts[:, st.ends[..., 1]] - pts[:, st.ends[..., 0]]  # (b, n, 18, 3)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    a_mat = np.zeros((b, n, 9, 3, 27))
    mod_i, col = np.nonzero(st.local[..., 0] >= 0)
    a_mat[:, mod_i, st.local[mod_i, col, 0], :, col] = d[:, mod_i, col].transpose(1, 0, 2)
    mod_i, col = np.nonzero(st.local[..., 1] >= 0)
    a_mat[:, mod_i, st.local[mod_i, col, 1], :, col] = -d[:, mod_i, col].transpose(1, 0, 2)
    # columns 18..26: p_j on H_j, its reaction on G_j, and through U(G) on every G_k
    g = pts[:, st.middle]  # (b, n, 3, 3)
    nu = cross3(g[:, :, 1] - g[:, :, 0], g[:, :, 2] - g[:, :, 0])
    size = np.linalg.norm(nu, axis=-1)
    u = nu / size[..., None]
    across = np.eye(3) - u[..., :, None] * u[..., None, :]  # (I - U U^T)
    edges = np.stack([g[:, :, 2] - g[:, :, 1], g[:, :, 0] - g[:, :, 2], g[:, :, 1] - g[:, :, 0]])
    # -s (dU/dG_k)^T p = (s / |nu|) [e_k]_x (I - U U^T) p, the same for every p_j
    pull = (s / size)[None, ..., None, None] * (_skew(edges) @ across[None])  # (k, b, n, 3, 3)
    eye = np.eye(3)
    for j in range(3):
        cols = slice(18 + 3 * j, 21 + 3 * j)
        a_mat[:, :, 3 + j, :, cols] += eye
        a_mat[:, :, j, :, cols] -= eye
        for k in range(3):
            a_mat[:, :, k, :, cols] += pull[k]
    # the columns of A^-1 that meet the top vertices' loads (the only non-zero right-hand side)
    inverse = _solve(a_mat.reshape(b, n, 27, 27), np.eye(27)[:, 18:])
    members = np.zeros((b, len(member_table(n, s > 0))))
    links = np.empty((b, n, 3, 3))
    load_top = plate.reshape(b, 3, 3)  # external forces on the module's top vertices
    for i in range(n - 1, -1, -1):
        sol = -inverse[:, i] @ load_top.reshape(b, 9, 1)
        sol = sol[..., 0]
        members[:, st.bars[i]] = sol[:, :18]
        links[:, i] = sol[:, 18:].reshape(b, 3, 3)
        if s > 0:
            members[:, st.offsets[i]] = -np.einsum("bji,bi->bj", links[:, i], u[:, i])
        # the pull of this module's bottom longerons on its bottom vertices
        pull_down = -sol[:, :6, None] * d[:, i, :6]  # towards G_j: the bar's end 0
        load_top = np.einsum("av,bvc->bac", st.vertex, pull_down)
    return members, links


def _solve(a_mat: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``a_mat^-1 rhs`` for matrices (..., 27, 27), rhs (27, k); NaN where one is singular."""
    try:
        return np.linalg.solve(a_mat, rhs)
    except np.linalg.LinAlgError:
        flat = a_mat.reshape(-1, *a_mat.shape[-2:])
        out = np.full((flat.shape[0], *rhs.shape), np.nan)
        for k in range(flat.shape[0]):
            try:
                out[k] = np.linalg.solve(flat[k], rhs)
            except np.linalg.LinAlgError:
                pass
        return out.reshape(*a_mat.shape[:-2], *rhs.shape)
