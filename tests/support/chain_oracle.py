"""An independent numpy model of a chain: the oracle of the compiled chain kernels.

The library's former numpy implementations of ``vgt.chain.chain_fk``,
``chain_ik``, ``chain_jacobian``, ``rotations_from_nodes`` / ``local_tops``
and ``vgt.truss.world_joints``, batched over ``...`` with a Python loop over
the modules, built on :mod:`tests.support.module_oracle`. Compare with
tolerances.
"""

from __future__ import annotations

import numpy as np

from vgt.geometry import ModuleGeometry

from . import module_oracle as mo


def chain_fk(geom: ModuleGeometry, act, initial=None):
    """``(nodes, rotations, angles, residual)``; NaN chains where a module has no solution."""
    act = np.asarray(act, dtype=float)
    theta, ok = mo.forward_angles(geom, act, initial)
    top, q, _, _ = mo.pose_from_angles(geom, theta)
    batch, n = act.shape[:-2], act.shape[-2]
    nodes = np.empty((*batch, n, 3))
    rots = np.empty((*batch, n, 3, 3))
    pos = np.zeros((*batch, 3))
    rot = np.broadcast_to(np.eye(3), (*batch, 3, 3))
    for i in range(n):
        pos = pos + np.einsum("...ij,...j->...i", rot, top[..., i, :])
        rot = rot @ q[..., i, :, :]
        nodes[..., i, :] = pos
        rots[..., i, :, :] = rot
    residual = np.max(mo.length_residual(geom, theta, act), axis=-1)
    return nodes, rots, theta, residual, ok


def rotations_from_nodes(nodes):
    nodes = np.asarray(nodes, dtype=float)
    n = nodes.shape[-2]
    prev = np.concatenate([np.zeros_like(nodes[..., :1, :]), nodes[..., :-1, :]], axis=-2)
    seg = nodes - prev
    with np.errstate(invalid="ignore", divide="ignore"):
        u = seg / np.linalg.norm(seg, axis=-1, keepdims=True)
    house = np.eye(3) - 2.0 * u[..., :, None] * u[..., None, :]
    rots = np.empty((*nodes.shape[:-1], 3, 3))
    rot = np.broadcast_to(np.eye(3), (*nodes.shape[:-2], 3, 3))
    for i in range(n):
        rot = house[..., i, :, :] @ rot @ mo.MIRROR
        rots[..., i, :, :] = rot
    return rots


def local_tops(nodes):
    nodes = np.asarray(nodes, dtype=float)
    rots = rotations_from_nodes(nodes)
    prev = np.concatenate([np.zeros_like(nodes[..., :1, :]), nodes[..., :-1, :]], axis=-2)
    prev_rot = np.concatenate(
        [np.broadcast_to(np.eye(3), (*nodes.shape[:-2], 1, 3, 3)), rots[..., :-1, :, :]], axis=-3
    )
    return np.einsum("...ji,...j->...i", prev_rot, nodes - prev)


def chain_ik(geom: ModuleGeometry, nodes):
    """``(actuators, code)``: NaN lengths where a module's code is not 0."""
    tops = local_tops(nodes)
    _, theta, code = mo.inverse(geom, tops)
    act = mo.actuator_lengths(mo.middle_nodes(geom, theta))
    return act, code


def chain_jacobian(geom: ModuleGeometry, act, nodes, rotations, angles):
    act = np.asarray(act, dtype=float)
    n = act.shape[-2]
    _, _, _, _, j_pos, j_rot = mo.pose_derivatives(geom, act, angles)
    batch = act.shape[:-2]
    eye = np.broadcast_to(np.eye(3), (*batch, 1, 3, 3))
    parent = np.concatenate([eye, rotations[..., :-1, :, :]], axis=-3)
    w_pos = parent @ j_pos
    w_rot = parent @ j_rot
    lever = nodes[..., -1:, :] - nodes
    cross = np.cross(w_rot, lever[..., :, :, None], axis=-2)
    jac = np.empty((*batch, 6, 3 * n))
    jac[..., :3, :] = np.moveaxis(w_pos + cross, -3, -2).reshape(*batch, 3, 3 * n)
    jac[..., 3:, :] = np.moveaxis(w_rot, -3, -2).reshape(*batch, 3, 3 * n)
    return jac


def world_joints(geom: ModuleGeometry, nodes, rots, angles):
    batch = nodes.shape[:-2]
    eye = np.broadcast_to(np.eye(3), (*batch, 1, 3, 3))
    frames = np.concatenate([eye, rots], axis=-3)
    origins = np.concatenate([np.zeros((*batch, 1, 3)), nodes], axis=-2)
    parent, base = frames[..., :-1, :, :], origins[..., :-1, :]
    verts = origins[..., :, None, :] + np.einsum("...ij,aj->...ai", frames, geom.vertices)
    g_loc = mo.middle_nodes(geom, angles)
    u_loc, _, _ = mo.middle_plane(g_loc)
    g_w = base[..., :, None, :] + np.einsum("...ij,...aj->...ai", parent, g_loc)
    u_w = np.einsum("...ij,...j->...i", parent, u_loc)
    h_w = g_w + geom.joint_offset * u_w[..., :, None, :]
    flat = (*batch, -1, 3)
    points = np.concatenate([verts.reshape(flat), g_w.reshape(flat), h_w.reshape(flat)], axis=-2)
    return points, parent
