"""Every joint and member of a chain configuration: the one joint/member table.

The joints of a chain configuration (world frame) are, in this order,

- the vertices ``T_{t,a} = O_t + R_t V_a`` of triangles ``t = 0..n`` (triangle 0
  is the base, triangle ``t`` the top of module ``t``), ``3 (n + 1)`` points;
- the middle nodes ``G_{i,j} = O_{i-1} + R_{i-1} G_j(theta_i)`` of module ``i``
  (bottom-half joints), ``3 n`` points;
- the top-half joints ``H_{i,j} = G_{i,j} + s R_{i-1} U_i``, ``3 n`` points.

Every member joins two of them. Per module ``i``:

- 6 bottom longerons ``G_j - V_a`` (``a`` the two ends of side ``j``),
- 3 actuators ``G_1-G_2``, ``G_2-G_3``, ``G_3-G_1`` (in the bottom half of the
  joint; with ``s > 0`` the joint is a short link, listed next),
- 3 offset links ``G_j - H_j`` (length ``s``; omitted when ``s = 0``),
- 6 top longerons ``H_j - T_a``,
- 3 top battens (the top triangle; module ``i``'s top is module ``i+1``'s bottom).

The base triangle's 3 battens come first, once for the chain.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from . import kernels
from . import module as mod
from .chain import ChainPose, chain_fk
from .errors import InputError
from .geometry import ModuleGeometry

__all__ = [
    "MEMBER_KINDS",
    "MemberTable",
    "Members",
    "joint_count",
    "joint_levels",
    "member_table",
    "members_self_clearance",
    "self_clearance",
    "truss_members",
    "world_joints",
]

MEMBER_KINDS = ("batten", "longeron", "actuator", "offset")

# side j joins the two vertices other than j (vertex j is opposite side j)
_SIDE_ENDS = np.array([[1, 2], [2, 0], [0, 1]])
_BATTENS = _SIDE_ENDS  # batten j is side j


@dataclass(frozen=True, eq=False)
class MemberTable:
    """Which joints every member of an ``n``-module chain joins, and what it is.

    Built once per ``(n, with_offset)`` by :func:`member_table` (the same
    object is returned for the same key; its arrays are read-only).

    Attributes
    ----------
    n : int
        Number of modules.
    with_offset : bool
        Whether the offset links ``G_j - H_j`` are members (``joint_offset > 0``).
    kind : array of str, shape (m,)
        One of :data:`MEMBER_KINDS`.
    module : array of int, shape (m,)
        Module index (0-based) of each member; the base battens are module -1.
    label : tuple of str, length m
        Human-readable names, e.g. ``"m2 actuator l3"``.
    ends : array of int, shape (m, 2)
        Indices of both end joints into the joints of :func:`world_joints`
        (shape ``(9 n + 3, 3)``, order of the module docstring).
    """

    n: int
    with_offset: bool
    kind: np.ndarray
    module: np.ndarray
    label: tuple[str, ...]
    ends: np.ndarray

    def __len__(self) -> int:
        return len(self.label)


def joint_count(n: int) -> int:
    """Number of joints ``9 n + 3`` of an ``n``-module chain."""
    return 9 * n + 3


@lru_cache(maxsize=64)
def joint_levels(n: int) -> tuple[np.ndarray, np.ndarray]:
    """How the modules move each joint of :func:`world_joints` (cached, read-only).

    Returns ``(level, local)``, int64 of shape (9 n + 3,): modules ``j < level``
    carry the joint rigidly, and module ``local`` (-1: none) moves it through its
    own face angles (the middle joints ``G`` and ``H`` of that module).
    """
    own = np.repeat(np.arange(n), 3)
    level = np.concatenate([np.repeat(np.arange(n + 1), 3), own, own]).astype(np.int64)
    local = np.concatenate([np.full(3 * (n + 1), -1), own, own]).astype(np.int64)
    level.flags.writeable = local.flags.writeable = False
    return level, local


def _vertex(t: int, a: int) -> int:
    """Joint index of vertex ``a`` of triangle ``t`` (0 = base, ``t`` = top of module ``t``)."""
    return 3 * t + a


def _middle(n: int, i: int, j: int, top_half: bool) -> int:
    """Joint index of middle node ``j`` of module ``i`` (``H`` if ``top_half``, else ``G``)."""
    return 3 * (n + 1) + (3 * n if top_half else 0) + 3 * i + j


def _module_rows(n: int, i: int, with_offset: bool) -> list[tuple[str, int, str, int, int]]:
    """Rows ``(kind, module, label, end, end)`` of module ``i``, in member order."""
    m = f"m{i + 1}"
    rows = []
    for j in range(3):
        for a in _SIDE_ENDS[j]:
            name = f"{m} bottom longeron G{j + 1}-V{a + 1}"
            rows.append(("longeron", i, name, _middle(n, i, j, False), _vertex(i, a)))
    for k, (p, q) in enumerate(mod.PAIRS):
        rows.append(
            (
                "actuator",
                i,
                f"{m} actuator l{k + 1}",
                _middle(n, i, p, False),
                _middle(n, i, q, False),
            )
        )
    if with_offset:
        for j in range(3):
            name = f"{m} offset link G{j + 1}"
            rows.append(("offset", i, name, _middle(n, i, j, False), _middle(n, i, j, True)))
    for j in range(3):
        for a in _SIDE_ENDS[j]:
            name = f"{m} top longeron G{j + 1}'-T{a + 1}"
            rows.append(("longeron", i, name, _middle(n, i, j, True), _vertex(i + 1, a)))
    for j in range(3):
        b0, b1 = _BATTENS[j]
        rows.append(
            ("batten", i, f"{m} top batten {j + 1}", _vertex(i + 1, b0), _vertex(i + 1, b1))
        )
    return rows


@lru_cache(maxsize=64)
def member_table(n: int, with_offset: bool) -> MemberTable:
    """The member table of an ``n``-module chain (cached, read-only).

    Parameters
    ----------
    n : int
        Number of modules, ``>= 1``.
    with_offset : bool
        Whether the offset links are members (``joint_offset > 0``).

    Returns
    -------
    MemberTable
        ``m = 3 + n (18 + 3 with_offset)`` members.
    """
    rows = [
        (
            "batten",
            -1,
            f"base batten {j + 1}",
            _vertex(0, _BATTENS[j][0]),
            _vertex(0, _BATTENS[j][1]),
        )
        for j in range(3)
    ]
    for i in range(n):
        rows.extend(_module_rows(n, i, bool(with_offset)))
    kind = np.array([row[0] for row in rows])
    module = np.array([row[1] for row in rows])
    ends = np.array([[row[3], row[4]] for row in rows], dtype=int)
    for arr in (kind, module, ends):
        arr.setflags(write=False)
    return MemberTable(n, bool(with_offset), kind, module, tuple(row[2] for row in rows), ends)


def world_joints(geom: ModuleGeometry, pose: ChainPose) -> tuple[np.ndarray, np.ndarray]:
    """Every joint of configurations in the world frame.

    Parameters
    ----------
    geom : ModuleGeometry
    pose : ChainPose
        Forward kinematics, batch axis ``...`` allowed.

    Returns
    -------
    points : array, shape (..., 9 n + 3, 3)
        The joints, in the order of the module docstring (the compiled kernel
        ``vgt.kernels.kinematics.chain_joints``).
    parent : array, shape (..., n, 3, 3)
        ``R_0 .. R_{n-1}``: the bottom frame of each module.
    """
    batch, n = pose.nodes.shape[:-2], pose.nodes.shape[-2]
    b = int(np.prod(batch, dtype=np.int64))

    def flat(arr: np.ndarray, *tail: int) -> np.ndarray:
        return np.ascontiguousarray(arr, dtype=np.float64).reshape(b, n, *tail)

    points, parent = np.empty((b, joint_count(n), 3)), np.empty((b, n, 3, 3))
    kernels.kinematics.chain_joints(
        geom.packed,
        flat(pose.angles, 3),
        flat(pose.nodes, 3),
        flat(pose.rotations, 3, 3),
        points,
        parent,
    )
    return points.reshape(*batch, joint_count(n), 3), parent.reshape(*batch, n, 3, 3)


@dataclass(frozen=True)
class Members:
    """Segments of a truss configuration.

    Attributes
    ----------
    segments : array, shape (..., m, 2, 3)
        End points of each member in the world frame.
    kind : array of str, shape (m,)
        One of ``"batten"``, ``"longeron"``, ``"actuator"``, ``"offset"``.
    module : array of int, shape (m,)
        Module index (0-based) of each member; the base battens are module -1.
    label : list of str, length m
        Human-readable names, e.g. ``"m2 actuator l3"``.
    """

    segments: np.ndarray
    kind: np.ndarray
    module: np.ndarray
    label: list[str]


def truss_members(
    geom: ModuleGeometry, actuators: ArrayLike | None = None, pose: ChainPose | None = None
) -> Members:
    """Every member of a configuration as a world-frame segment.

    Parameters
    ----------
    geom : ModuleGeometry
    actuators : array, shape (..., n, 3), optional
        Actuator lengths; needed unless ``pose`` is given.
    pose : ChainPose, optional
        The chain's forward kinematics, if already computed.

    Returns
    -------
    Members
        In the order of :func:`member_table`.
    """
    if pose is None:
        if actuators is None:
            raise InputError("actuators", None, "needed unless pose is given")
        pose = chain_fk(geom, actuators)
    table = member_table(pose.nodes.shape[-2], geom.joint_offset > 0)
    points, _ = world_joints(geom, pose)
    segments = points[..., table.ends, :]
    return Members(segments, table.kind.copy(), table.module.copy(), list(table.label))


def self_clearance(
    geom: ModuleGeometry,
    actuators: ArrayLike | None = None,
    radius: float = 0.0,
    pose: ChainPose | None = None,
) -> np.ndarray:
    """Least surface distance between members of modules two or more apart: the arm's own.

    Adjacent modules share a plate, and their members meet at its joints, so
    they are not compared (docs/conventions.md, "The arm against itself").
    The base battens count as module 0, below module 1.

    Parameters
    ----------
    geom : ModuleGeometry
    actuators : array, shape (..., n, 3), optional
        Actuator lengths; needed unless ``pose`` is given.
    radius : float
        Every member's radius (length unit); surfaces are ``2 radius`` closer
        than the members' axes.
    pose : ChainPose, optional
        The chain's forward kinematics, if already computed.

    Returns
    -------
    array, shape (...)
        Segment distance minus ``2 radius`` of the closest pair of members
        (length unit), exact (``vgt.kernels.self_clearance``); ``inf`` for
        a single module.
    """
    if pose is None:
        if actuators is None:
            raise InputError("actuators", None, "needed unless pose is given")
        pose = chain_fk(geom, actuators)
    table = member_table(pose.nodes.shape[-2], geom.joint_offset > 0)
    points, _ = world_joints(geom, pose)  # the members' ends by index: no segment copies
    pts = np.ascontiguousarray(points, dtype=float)
    ends = np.ascontiguousarray(table.ends, dtype=np.int64)
    mods = np.ascontiguousarray(table.module, dtype=np.int64)
    out, _ = kernels.self_clearance.self_minima(
        pts.reshape(-1, *pts.shape[-2:]), ends, mods, float(radius)
    )
    return out.reshape(pts.shape[:-2])


def members_self_clearance(segments: np.ndarray, module: np.ndarray, radius: float) -> np.ndarray:
    """:func:`self_clearance` of member segments (..., m, 2, 3) of modules ``module`` (m,)."""
    seg = np.ascontiguousarray(segments, dtype=float)
    batch, m = seg.shape[:-3], seg.shape[-3]
    ends = np.arange(2 * m, dtype=np.int64).reshape(m, 2)
    mods = np.ascontiguousarray(module, dtype=np.int64)
    out, _ = kernels.self_clearance.self_minima(
        seg.reshape(-1, 2 * m, 3), ends, mods, float(radius)
    )
    return out.reshape(batch)
