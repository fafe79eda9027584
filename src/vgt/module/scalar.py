"""Plain-Python versions of the one-module formulas, for unbatched calls.

The batch functions pay numpy's per-call overhead (about 1 us per array
operation), which dominates for a single module. These scalar versions of the
same formulas serve :func:`vgt.module.inverse` and :func:`vgt.module.forward`
on one module; tests check they agree with the batch path.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ..geometry import ModuleGeometry
from .equations import REL_TOL

__all__ = ["INWARD_YZ", "forward_one", "inverse_one", "lengths_one"]

INWARD_YZ = ((1.0, 0.0), (-0.5, math.sqrt(3.0) / 2), (-0.5, -math.sqrt(3.0) / 2))
"""``(y, z)`` of the inward side directions ``e_i`` (their ``x`` is 0), as Python floats."""


def inverse_one(
    geom: ModuleGeometry, x: float, y: float, z: float
) -> tuple[list[float] | None, list[float] | None, int]:
    """Closed-form inverse of :func:`vgt.module.inverse_angles` for one top centre.

    Parameters
    ----------
    geom : ModuleGeometry
    x, y, z : float
        Top centre ``Ot`` in the module's local frame.

    Returns
    -------
    cos, sin : list of 3 float, or None
        Cosines and sines of the assembly-branch face angles; None if unreachable.
    code : int
        Reachability code of :func:`vgt.module.inverse_angles` (0 reachable).
    """
    rho = math.sqrt(x * x + y * y + z * z)
    if not rho > 0 or not x > 0:
        return None, None, 1
    ux, uy, uz = x / rho, y / rho, z / rho
    n, r = geom.N, geom.r
    half_d = 0.5 * (rho - geom.joint_offset)
    b = n * ux
    cos, sin = [0.0] * 3, [0.0] * 3
    for i, (ey, ez) in enumerate(INWARD_YZ):
        a = n * (uy * ey + uz * ez)
        c = half_d + (r / n) * a
        r2 = a * a + b * b
        disc = r2 - c * c
        if disc < 0:
            return None, None, 2 + i
        w = math.sqrt(disc)
        cp, sp = (a * c - b * w) / r2, (b * c + a * w) / r2
        cm, sm = (a * c + b * w) / r2, (b * c - a * w) / r2
        if sp > 0 and not (sm > 0 and cm < cp):
            cos[i], sin[i] = cp, sp
        elif sm > 0:
            cos[i], sin[i] = cm, sm
        else:
            return None, None, 2 + i
    return cos, sin, 0


def lengths_one(geom: ModuleGeometry, cos: list[float], sin: list[float]) -> list[float]:
    """Actuator lengths ``[l1, l2, l3]`` from face-angle cosines and sines (3 floats each)."""
    n, r = geom.N, geom.r
    n2 = n * n
    base = geom.batten**2 / 4 + 2 * n2
    out = []
    for i in range(3):
        j = (i + 1) % 3
        sq = base + n2 * (cos[i] * cos[j] - 2 * sin[i] * sin[j]) - 3 * n * r * (cos[i] + cos[j])
        out.append(math.sqrt(sq))
    return out


def forward_one(
    geom: ModuleGeometry, lengths: list[float], initial: ArrayLike | None = None
) -> np.ndarray | None:
    """Scalar Newton for one module's assembly-branch angles, or None to use the batch path.

    Same equations and cyclic step as :func:`vgt.module.forward_kinematics.newton`.

    Parameters
    ----------
    geom : ModuleGeometry
    lengths : list of 3 float
        Actuator lengths.
    initial : array, shape (3,), optional
        Face angles (rad) to start from; default the symmetric module.

    Returns
    -------
    theta : array, shape (3,), or None
        Face angles (rad); None where Newton does not converge on the branch
        (``theta > 90 deg``), so that the batch path with its backtracking and
        continuation decides those cases.
    """
    n, r, l0, l = geom.N, geom.r, geom.batten, geom.longeron
    a, b, e = 4 * n * n, -8 * n * n, -12 * n * r
    consts = [8 * l * l - l0 * l0 - 4 * lk * lk for lk in lengths]
    scale = [4 * lk * lk for lk in lengths]
    if initial is None:
        mean = sum(lengths) / 3.0
        disc = r * r - (8 * l * l - l0 * l0 - 4 * mean * mean - 8 * n * n) / 12.0
        cos0 = (r - math.sqrt(disc)) / n if disc >= 0 else 2.0
        if not -1.0 <= cos0 <= 1.0:
            return None
        theta = [math.acos(cos0)] * 3  # symmetric_angle, scalar
    else:
        theta = [float(v) for v in np.asarray(initial, dtype=float).reshape(3)]
    for _ in range(30):
        c = [math.cos(t) for t in theta]
        s = [math.sin(t) for t in theta]
        res, da, db = [], [], []
        for k in range(3):
            j = (k + 1) % 3
            res.append(a * c[k] * c[j] + b * s[k] * s[j] + e * (c[k] + c[j]) + consts[k])
            da.append(-a * s[k] * c[j] + b * c[k] * s[j] - e * s[k])
            db.append(-a * c[k] * s[j] + b * s[k] * c[j] - e * s[j])
        if max(abs(res[k]) / scale[k] for k in range(3)) <= 0.25 * REL_TOL:
            break
        det = da[0] * da[1] * da[2] + db[0] * db[1] * db[2]
        if det == 0:
            return None
        r0, r1, r2 = -res[0], -res[1], -res[2]
        x0 = (r0 * da[1] * da[2] - db[0] * r1 * da[2] + db[0] * db[1] * r2) / det
        x1 = (r1 * da[2] * da[0] - db[1] * r2 * da[0] + db[1] * db[2] * r0) / det
        x2 = (r2 * da[0] * da[1] - db[2] * r0 * da[1] + db[2] * db[0] * r1) / det
        theta = [theta[0] + x0, theta[1] + x1, theta[2] + x2]
    else:
        return None
    if not all(0.5 * math.pi < t < math.pi for t in theta):
        return None
    return np.array(theta)
