"""End points of every member of a chain configuration, for drawing and collision.

Per module ``i`` (world frame), with bottom vertices ``V_a``, middle nodes
``G_j`` (bottom-half joints), offset joints ``G'_j = G_j + s U`` and top
vertices ``T_a = O_i + R_i V_a^local``:

- 6 bottom longerons ``G_j - V_a`` (``a`` the two ends of side ``j``),
- 3 actuators ``G_1-G_2``, ``G_2-G_3``, ``G_3-G_1`` (in the bottom half of the
  joint; with ``s > 0`` the joint is a short link, listed next),
- 3 offset links ``G_j - G'_j`` (length ``s``; omitted when ``s = 0``),
- 6 top longerons ``G'_j - T_a``,
- 3 top battens (the top triangle; module ``i``'s top is module ``i+1``'s bottom).

The base triangle's 3 battens come first, once for the chain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import module as mod
from .chain import ChainPose, chain_fk
from .geometry import ModuleGeometry

__all__ = ["MEMBER_KINDS", "Members", "truss_members"]

MEMBER_KINDS = ("batten", "longeron", "actuator", "offset")

# side j joins the two vertices other than j (vertex j is opposite side j)
_SIDE_ENDS = np.array([[1, 2], [2, 0], [0, 1]])
_BATTENS = _SIDE_ENDS  # batten j is side j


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


def _member_table(n: int, with_offset: bool):
    """Index table of (kind, module, label, end-point selectors), shared by every batch."""
    rows = []
    for j in range(3):
        rows.append(
            (
                "batten",
                -1,
                f"base batten {j + 1}",
                ("V", -1, _BATTENS[j][0]),
                ("V", -1, _BATTENS[j][1]),
            )
        )
    for i in range(n):
        m = f"m{i + 1}"
        for j in range(3):
            for a in _SIDE_ENDS[j]:
                rows.append(
                    (
                        "longeron",
                        i,
                        f"{m} bottom longeron G{j + 1}-V{a + 1}",
                        ("G", i, j),
                        ("V", i - 1, a),
                    )
                )
        for k, (p, q) in enumerate(mod.PAIRS):
            rows.append(("actuator", i, f"{m} actuator l{k + 1}", ("G", i, p), ("G", i, q)))
        if with_offset:
            for j in range(3):
                rows.append(("offset", i, f"{m} offset link G{j + 1}", ("G", i, j), ("H", i, j)))
        for j in range(3):
            for a in _SIDE_ENDS[j]:
                rows.append(
                    (
                        "longeron",
                        i,
                        f"{m} top longeron G{j + 1}'-T{a + 1}",
                        ("H", i, j),
                        ("V", i, a),
                    )
                )
        for j in range(3):
            rows.append(
                (
                    "batten",
                    i,
                    f"{m} top batten {j + 1}",
                    ("V", i, _BATTENS[j][0]),
                    ("V", i, _BATTENS[j][1]),
                )
            )
    return rows


def truss_members(geom: ModuleGeometry, actuators=None, pose: ChainPose | None = None) -> Members:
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
    """
    if pose is None:
        pose = chain_fk(geom, actuators)
    nodes, rots = pose.nodes, pose.rotations
    n = nodes.shape[-2]
    batch = nodes.shape[:-2]
    eye = np.broadcast_to(np.eye(3), (*batch, 1, 3, 3))
    frames = np.concatenate([eye, rots], axis=-3)  # R_0 .. R_n
    origins = np.concatenate([np.zeros((*batch, 1, 3)), nodes], axis=-2)  # O_0 .. O_n
    # vertices of triangles 0..n in the world: O_i + R_i V_a
    verts = origins[..., :, None, :] + np.einsum("...ij,aj->...ai", frames, geom.vertices)
    g_local = mod.middle_nodes(geom, pose.angles)  # (..., n, 3, 3)
    parent, base = frames[..., :-1, :, :], origins[..., :-1, :]
    g_world = base[..., :, None, :] + np.einsum("...ij,...aj->...ai", parent, g_local)
    u_local, _, _ = mod._plane(g_local)
    u_world = np.einsum("...ij,...j->...i", parent, u_local)
    h_world = g_world + geom.joint_offset * u_world[..., :, None, :]
    table = _member_table(n, geom.joint_offset > 0)
    points = {"V": verts, "G": g_world, "H": h_world}

    def gather(sel):
        key, i, j = sel
        idx = i + 1 if key == "V" else i
        return points[key][..., idx, j, :]

    ends = [np.stack([gather(row[3]), gather(row[4])], axis=-2) for row in table]
    segments = np.stack(ends, axis=-3)
    kind = np.array([row[0] for row in table])
    module = np.array([row[1] for row in table])
    return Members(segments, kind, module, [row[2] for row in table])
