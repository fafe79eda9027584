r"""A certified outer bound of what the stroke lets the tip reach, computed once per design.

:func:`~vgt.planning.physical.bounds.max_reach` bounds the tip by ``n (2 l + s)``
whatever the actuators. With the stroke the bound is much smaller, and it is
proved here by interval branch and bound on one module's face angles (no
sampling decides anything):

- A module's top centre is ``Ot = (2 d + s) U`` with ``U`` the middle plane's
  unit normal and ``d = G_1 . U`` (:mod:`vgt.module.pose`). The plane contains
  the centroid ``c = (G_1 + G_2 + G_3) / 3``, so ``|d| = |c . U| <= |c|`` and
  ``|Ot| <= 2 |c| + s``, with equality for a straight module.
- With ``G_i = M_i + N (cos t_i e_i + sin t_i n0)``, ``sum M_i = 0``,
  ``e_i . e_j = -1/2`` (``i != j``) and ``n0`` normal to the ``e_i``:
  ``9 |c|^2 / N^2 = F = sum C_i^2 - (C_1 C_2 + C_2 C_3 + C_3 C_1) + (S_1 + S_2 + S_3)^2``
  (``C_i = cos t_i``, ``S_i = sin t_i``), and actuator ``k`` (middle nodes
  ``k``, ``k' = k + 1 mod 3``) has
  ``l_k^2 = |a_k|^2 + 2 N (C_k' a_k . e_k' - C_k a_k . e_k) + N^2 (C_k^2 + C_k'^2 + C_k C_k')
  + N^2 (S_k' - S_k)^2``, ``a_k = M_k' - M_k``.
- Over boxes of ``t`` in ``[-pi, pi]^3`` (every angle, whatever the assembly
  mode), interval arithmetic bounds ``F`` above and every ``l_k^2`` on both
  sides. A box is dropped when some ``l_k`` is surely outside
  ``[actuator_min, actuator_max]`` or its bound on ``F`` is below ``F`` at a
  stroke-feasible point already found; the rest are halved in every angle
  until the largest bound is within ``gap`` of the best point.

The module bound ``R_1 = 2 (N / 3) sqrt(F_max) + s`` (``F_max`` the largest
remaining bound, widened by ``1e-9`` for rounding) holds for every module
whose actuators are in the stroke; the tip of ``n`` modules is within
``n R_1`` of the base centre (triangle inequality along the top centres). The
best point found is a witness: a module at ``R_1`` less ``gap`` (relative)
exists, so the bound is nearly tight.

Per direction (:func:`stroke_support`, the support function of the reachable
tip set bounded above): the same branch and bound over the physical modes
(face angles in ``[0, pi]``) bounds the angle ``gamma`` between ``U`` and the
module's axis (:func:`module_tilt`, from interval bounds on ``w . n0 / |w|``,
``w`` the middle plane's unnormalised normal, and on ``d``). Module ``i`` then
moves the tip within ``(2 i - 1) gamma`` of the base axis, which bounds the
reach sideways and backwards. Both are cached per design: in the process
(``functools``) and on disk (:func:`cache_file`, a JSON file keyed by the design
and by the proofs' sources), so a new process reads the bounds instead of
running the branch and bounds again (0.5-1.5 s).

The stroke is widened by the from-scratch check's tolerance
(:data:`~vgt.planning.physical.check.CHECK_TOL`, an actuator may be that far
outside it), and a refusal leaves that tolerance on the tip too: a target the
check would accept is never refused.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from ...geometry import ModuleGeometry
from ...scene import Scene
from .check import CHECK_TOL

__all__ = [
    "cache_file",
    "chain_stroke_reach",
    "module_stroke_reach",
    "module_tilt",
    "stroke_reach_refusal",
    "stroke_support",
]

#: Relative gap of the branch and bound: the bound on ``|c|^2`` stops within this
#: fraction of the best stroke-feasible point found.
REACH_GAP = 1e-5
#: Absolute tolerance of the branch and bound on ``U . n0`` (and, times the longeron, on ``d``).
TILT_TOL = 1e-4
_MAX_BOXES = 400_000  # a branch and bound stops (with a looser, still valid bound) past this
_ROUNDING = 1e-9  # relative widening of the final bound, far above the rounding of F


def _cos_sin_ranges(lo: np.ndarray, hi: np.ndarray):
    """Exact ranges of cos and sin over ``[lo, hi]`` (elementwise, ``hi - lo <= 2 pi``)."""
    c_lo = np.minimum(np.cos(lo), np.cos(hi))
    c_hi = np.maximum(np.cos(lo), np.cos(hi))
    s_lo = np.minimum(np.sin(lo), np.sin(hi))
    s_hi = np.maximum(np.sin(lo), np.sin(hi))

    def has(point):  # an angle point + 2 pi k inside [lo, hi]
        k = np.ceil((lo - point) / (2.0 * math.pi))
        return point + 2.0 * math.pi * k <= hi

    c_hi = np.where(has(0.0), 1.0, c_hi)
    c_lo = np.where(has(math.pi), -1.0, c_lo)
    s_hi = np.where(has(math.pi / 2), 1.0, s_hi)
    s_lo = np.where(has(-math.pi / 2), -1.0, s_lo)
    return (c_lo, c_hi), (s_lo, s_hi)


def _mul(x, y):
    p = np.stack([x[0] * y[0], x[0] * y[1], x[1] * y[0], x[1] * y[1]])
    return p.min(axis=0), p.max(axis=0)


def _sq(x):
    lo2, hi2 = x[0] * x[0], x[1] * x[1]
    low = np.where((x[0] <= 0) & (x[1] >= 0), 0.0, np.minimum(lo2, hi2))
    return low, np.maximum(lo2, hi2)


def _add(*xs):
    return sum(x[0] for x in xs), sum(x[1] for x in xs)


def _scale(x, a):
    return (a * x[0], a * x[1]) if a >= 0 else (a * x[1], a * x[0])


def _terms(geom: ModuleGeometry, lo: np.ndarray, hi: np.ndarray):
    """Interval bounds ``(F, [l_k^2 for k])`` on boxes ``[lo, hi]`` (K, 3) of face angles."""
    C, S = [], []
    for i in range(3):
        c, s = _cos_sin_ranges(lo[:, i], hi[:, i])
        C.append(c)
        S.append(s)
    F = _add(
        *(_sq(C[i]) for i in range(3)),
        _scale(_add(_mul(C[0], C[1]), _mul(C[1], C[2]), _mul(C[2], C[0])), -1.0),
        _sq(_add(S[0], S[1], S[2])),
    )
    return F, [_length_sq(geom, k, C, S) for k in range(3)]


def _length_sq(geom: ModuleGeometry, k: int, C, S):
    """Interval ``l_k^2`` (the module docstring's expansion) from intervals of cos and sin."""
    kp = (k + 1) % 3
    M, e, N = geom.midpoints, geom.inward, geom.N
    a = M[kp] - M[k]
    const = float(a @ a)
    lin = _add(_scale(C[kp], 2.0 * N * float(a @ e[kp])), _scale(C[k], -2.0 * N * float(a @ e[k])))
    quad = _scale(_add(_sq(C[k]), _sq(C[kp]), _mul(C[k], C[kp])), N * N)
    side = _scale(_sq(_add(S[kp], _scale(S[k], -1.0))), N * N)
    total = _add(lin, quad, side)
    return total[0] + const, total[1] + const


def _exact(geom: ModuleGeometry, theta: np.ndarray):
    """``F`` and the actuator lengths ``l_k`` at face angles ``theta`` (K, 3), by the formulas."""
    pt = np.stack([theta, theta], axis=0)
    F, ls = _terms(geom, pt[0], pt[1])
    return F[1], np.sqrt(np.maximum(np.stack([l[1] for l in ls], axis=1), 0.0))


def _div_positive(x, y):
    """Interval ``x / y`` for an interval ``y`` with ``y[0] > 0``."""
    q = np.stack([x[0] / y[0], x[0] / y[1], x[1] / y[0], x[1] / y[1]])
    return q.min(axis=0), q.max(axis=0)


def _plane_terms(geom: ModuleGeometry, lo: np.ndarray, hi: np.ndarray):
    """Interval bounds on ``U . n0`` and ``d`` on boxes of face angles (K, 3).

    ``U = w / |w|``, ``w = (G_2 - G_1) x (G_3 - G_1)`` and ``d = c . U`` (the
    centroid ``c`` lies in the plane). Where ``|w|`` may vanish the bounds are
    ``[-1, 1]`` and ``[-inf, inf]``.
    """
    C, S = [], []
    for i in range(3):
        c, s = _cos_sin_ranges(lo[:, i], hi[:, i])
        C.append(c)
        S.append(s)
    M, e, N = geom.midpoints, geom.inward, geom.N
    G = [
        [_scale(S[i], N)] + [_add(_scale(C[i], N * e[i, k]), (M[i, k], M[i, k])) for k in (1, 2)]
        for i in range(3)
    ]
    A = [_add(G[1][k], _scale(G[0][k], -1.0)) for k in range(3)]
    B = [_add(G[2][k], _scale(G[0][k], -1.0)) for k in range(3)]
    w = [
        _add(
            _mul(A[(k + 1) % 3], B[(k + 2) % 3]), _scale(_mul(A[(k + 2) % 3], B[(k + 1) % 3]), -1.0)
        )
        for k in range(3)
    ]
    norm_sq = _add(*(_sq(w[k]) for k in range(3)))
    norm = (np.sqrt(norm_sq[0]), np.sqrt(norm_sq[1]))
    centroid = [_scale(_add(G[0][k], G[1][k], G[2][k]), 1.0 / 3.0) for k in range(3)]
    cw = _add(*(_mul(centroid[k], w[k]) for k in range(3)))
    safe = norm[0] > 0
    den = (np.where(safe, norm[0], 1.0), np.where(safe, norm[1], 1.0))
    tilt, dist = _div_positive(w[0], den), _div_positive(cw, den)
    tilt = (
        np.where(safe, np.maximum(tilt[0], -1.0), -1.0),
        np.where(safe, np.minimum(tilt[1], 1.0), 1.0),
    )
    dist = (np.where(safe, dist[0], -np.inf), np.where(safe, dist[1], np.inf))
    return tilt, dist


def _maximise(
    geom: ModuleGeometry,
    domain: tuple[float, float],
    upper,
    exact,
    tol,
    lengths_sq=None,
    max_boxes: int = _MAX_BOXES,
):
    """Interval branch and bound: ``(bound, best)`` of an objective over the stroke.

    ``upper(lo, hi)`` bounds the objective above on boxes, ``exact(theta)``
    evaluates it; ``bound >= objective`` at every configuration with face angles
    in ``domain^3`` and every actuator in the stroke (widened by ``CHECK_TOL``).
    ``lengths_sq(lo, hi)``, when given, encloses the three ``l_k^2`` on boxes
    (a list of ``(lo, hi)``) instead of :func:`_length_sq`.
    It stops once ``bound <= best + tol(best)``, ``best`` the value at a
    stroke-feasible point found, or when more than ``max_boxes`` boxes remain
    (the bound is then looser, still valid).
    """
    a_min, a_max = geom.actuator_min, geom.actuator_max
    # the stroke widened by the check's tolerance and by far more than rounding, so no box
    # the check could accept is dropped
    lo_a, hi_a = max(a_min - CHECK_TOL, 0.0), a_max + CHECK_TOL
    amin2, amax2 = lo_a * lo_a * (1.0 - _ROUNDING), hi_a * hi_a * (1.0 + _ROUNDING)
    edges = np.linspace(domain[0], domain[1], 17)
    grid = np.stack(np.meshgrid(*(np.arange(16),) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    lo, hi = edges[grid], edges[grid + 1]
    corners = np.stack(np.meshgrid(*([0.0, 1.0],) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    best = -math.inf
    while True:
        if lengths_sq is None:
            C, S = zip(*(_cos_sin_ranges(lo[:, i], hi[:, i]) for i in range(3)), strict=True)
            squares = [_length_sq(geom, k, C, S) for k in range(3)]
        else:
            squares = lengths_sq(lo, hi)
        keep = np.ones(len(lo), dtype=bool)
        for low, high in squares:
            keep &= (high >= amin2) & (low <= amax2)
        mid = 0.5 * (lo + hi)
        _, l_mid = _exact(geom, mid)
        ok = keep & np.all((l_mid >= a_min) & (l_mid <= a_max), axis=1)
        if np.any(ok):
            best = max(best, float(np.max(exact(mid[ok]))))
        up = np.full(len(lo), -math.inf)
        up[keep] = upper(lo[keep], hi[keep])  # only the boxes still in the stroke
        keep &= up > best
        lo, hi, up = lo[keep], hi[keep], up[keep]
        if len(lo) == 0:  # every box below the best point: it is the maximum
            return best, best
        top = float(up.max())
        if top <= best + tol(best) or 8 * len(lo) > max_boxes:
            return top, best
        # halve every angle of the boxes that can still hold a better point
        half = 0.5 * (hi - lo)
        lo = (lo[:, None, :] + corners[None, :, :] * half[:, None, :]).reshape(-1, 3)
        hi = lo + np.repeat(half, 8, axis=0)


def cache_file() -> Path:
    """The JSON file of the bounds computed so far (one entry per design and quantity).

    In ``$VGT_CACHE_DIR`` when it is set, else the user's cache folder
    (``$XDG_CACHE_HOME/vgt`` or ``~/.cache/vgt``). Its name carries a hash of
    this module's source and of :mod:`~vgt.planning.physical.stroke_hole`'s (which
    stores its bounds here too), so an edit of a proof never reads an older bound.
    """
    base = os.environ.get("VGT_CACHE_DIR")
    if base is None:
        base = str(Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "vgt")
    return Path(base) / f"stroke_reach-{_source_digest()}.json"


@functools.lru_cache(maxsize=1)
def _source_digest() -> str:
    here = Path(__file__)
    sources = (here, here.with_name("stroke_hole.py"))
    return hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()[:16]


_READ: dict[Path, tuple[tuple[int, int], dict]] = {}  # path -> ((mtime_ns, size), entries)


def _read_cache(path: Path) -> dict:
    """The cache's entries (a copy), parsed again only when the file has changed."""
    try:
        st = path.stat()
        stamp = (st.st_mtime_ns, st.st_size)
        if path in _READ and _READ[path][0] == stamp:
            return dict(_READ[path][1])
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    data = data if isinstance(data, dict) else {}
    _READ[path] = (stamp, data)
    return dict(data)


_ANNOUNCED: set[Path] = set()


def _on_disk(name: str, args: tuple, compute) -> tuple[float, float]:
    """``compute()`` (two floats), read from :func:`cache_file` when stored there, else stored.

    A missing, unreadable or read-only cache only costs the computation.
    """
    path = cache_file()
    key = f"{name} {json.dumps([float(a) for a in args])}"
    got = _read_cache(path).get(key)
    if (
        isinstance(got, list)
        and len(got) == 2
        and all(isinstance(v, float) and math.isfinite(v) for v in got)
    ):
        return got[0], got[1]
    # the one slow step a design meets on first use: say so once, as a compile on first use would
    if path not in _ANNOUNCED:
        _ANNOUNCED.add(path)
        print(
            f"vgt: proving this design's stroke bounds once (a few seconds; cached in {path})",
            file=sys.stderr,
        )
    value = tuple(float(v) for v in compute())
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        data = _read_cache(path)  # another process may have added entries meanwhile
        data[key] = list(value)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data))
        os.replace(tmp, path)  # atomic: a reader sees the old file or the new one
    except OSError:
        pass
    return value[0], value[1]


@functools.lru_cache(maxsize=64)
def _module_bound(l0: float, l: float, s: float, a_min: float, a_max: float, gap: float):
    """``(bound on F, best F)`` over every mode (face angles in ``[-pi, pi]``)."""
    geom = ModuleGeometry(l0, l, s, a_min, a_max)

    def compute():
        up, best = _maximise(
            geom,
            (-math.pi, math.pi),
            lambda lo, hi: _terms(geom, lo, hi)[0][1],
            lambda theta: _exact(geom, theta)[0],
            lambda best: gap * max(best, 0.0),
        )
        return up * (1.0 + _ROUNDING), best

    return _on_disk("module_bound", (l0, l, s, a_min, a_max, gap), compute)


@functools.lru_cache(maxsize=64)
def _module_tilt(l0: float, l: float, s: float, a_min: float, a_max: float, tol: float):
    """``(lower bound on U . n0, lower bound on d)`` over the physical modes."""
    geom = ModuleGeometry(l0, l, s, a_min, a_max)

    def exact_plane(theta):
        return [np.asarray(v[0]) for v in _plane_terms(geom, theta, theta)]

    def compute():
        neg_tilt = _maximise(
            geom,
            (0.0, math.pi),
            lambda lo, hi: -_plane_terms(geom, lo, hi)[0][0],
            lambda theta: -exact_plane(theta)[0],
            lambda best: tol,
        )[0]
        neg_dist = _maximise(
            geom,
            (0.0, math.pi),
            lambda lo, hi: -_plane_terms(geom, lo, hi)[1][0],
            lambda theta: -exact_plane(theta)[1],
            lambda best: tol * geom.longeron,
        )[0]
        return -neg_tilt - _ROUNDING, -neg_dist * (1.0 + _ROUNDING) - _ROUNDING * geom.longeron

    return _on_disk("module_tilt", (l0, l, s, a_min, a_max, tol), compute)


def module_stroke_reach(geom: ModuleGeometry, gap: float = REACH_GAP) -> tuple[float, float]:
    """A proved bound on one module's ``|Ot|`` over its stroke, and a reached value (length unit).

    Returns
    -------
    bound : float
        ``|Ot| <= bound`` for every configuration with every actuator in
        ``[actuator_min, actuator_max]`` (module docstring).
    witness : float
        ``2 |c| + s`` at a stroke-feasible configuration found: the bound is
        at most about ``gap`` (relative, on ``|c|^2``) above the best such value.
    """
    F_up, F_best = _module_bound(
        geom.batten, geom.longeron, geom.joint_offset, geom.actuator_min, geom.actuator_max, gap
    )
    radius = geom.N / 3.0
    return 2.0 * radius * math.sqrt(F_up) + geom.joint_offset, (
        2.0 * radius * math.sqrt(F_best) + geom.joint_offset
    )


def module_tilt(geom: ModuleGeometry, tol: float = TILT_TOL) -> float | None:
    """A proved bound (rad, below ``pi / 2``) on the angle between a module's axis and ``U``.

    Over the physical modes (every face angle in ``[0, pi]``: every middle node
    above the base plane) with every actuator in the stroke; the top centre
    ``Ot = (2 d + s) U`` then points within this angle of the axis ``n0``, and
    the top's axis ``Q n0 = 2 (U . n0) U - n0`` within twice it. None when no
    such bound is proved (``U . n0 > 0`` and ``2 d + s > 0`` on every box).
    """
    cos_lb, d_lb = _module_tilt(
        geom.batten, geom.longeron, geom.joint_offset, geom.actuator_min, geom.actuator_max, tol
    )
    if not (cos_lb > 0.0 and 2.0 * d_lb + geom.joint_offset > 0.0):
        return None
    return math.acos(min(1.0, cos_lb))


def stroke_support(scene: Scene, direction) -> float:
    """A proved bound on ``direction . tip`` over the stroke's physical configurations.

    Module ``i`` (1-based) moves the tip by ``Ot_i``, ``|Ot_i| <= R_1``
    (:func:`module_stroke_reach`), along a direction within ``(2 i - 1) gamma``
    of the base axis ``(1, 0, 0)`` (``gamma`` from :func:`module_tilt`: each
    module turns the axis by at most ``2 gamma``, the angles adding up along
    the chain). For a unit ``direction`` at angle ``phi`` from the base axis
    this gives ``sum_i R_1 max(0, cos(max(0, phi - (2 i - 1) gamma)))``
    (length unit); ``n R_1`` when :func:`module_tilt` proves no bound.
    """
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    reach = module_stroke_reach(scene.module)[0]
    gamma = module_tilt(scene.module)
    if gamma is None:
        return scene.n_modules * reach
    phi = math.acos(min(1.0, max(-1.0, float(u[0]))))
    cones = (2.0 * np.arange(1, scene.n_modules + 1) - 1.0) * gamma
    return float(reach * np.sum(np.maximum(0.0, np.cos(np.maximum(0.0, phi - cones)))))


def chain_stroke_reach(scene: Scene) -> float:
    """A proved bound on ``|tip - base centre|`` with every actuator in its stroke (length unit).

    ``n_modules`` times :func:`module_stroke_reach`; cached per design.
    """
    return scene.n_modules * module_stroke_reach(scene.module)[0]


def stroke_reach_refusal(scene: Scene, target: np.ndarray) -> str | None:
    """Why ``target`` is beyond what the stroke lets the tip reach, or None if not proved.

    Refused when ``|target|`` exceeds :func:`chain_stroke_reach` (any mode), or
    ``target / |target|`` times ``|target|`` exceeds :func:`stroke_support` in
    that direction (the physical modes).
    """
    bound = chain_stroke_reach(scene)
    dist = float(np.linalg.norm(target))
    if dist > bound + CHECK_TOL:  # the check accepts a tip CHECK_TOL from the target
        return (
            f"|target| = {dist:.6g} exceeds the stroke-limited reach {bound:.6g} = "
            f"{scene.n_modules} modules x {bound / scene.n_modules:.6g}, the largest top-centre "
            "displacement of a module with its actuators in the stroke, proved by interval "
            "branch and bound on the face angles (no search)."
        )
    if dist == 0.0:
        return None
    support = stroke_support(scene, target)
    if dist <= support * (1.0 + _ROUNDING) + CHECK_TOL:
        return None
    angle = math.degrees(math.acos(min(1.0, max(-1.0, float(target[0]) / dist))))
    gamma = math.degrees(module_tilt(scene.module) or 0.0)  # not None: support < n R_1
    return (
        f"|target| = {dist:.6g} exceeds the stroke-limited reach {support:.6g} in its "
        f"direction ({angle:.4g} deg from the base axis): each module's top centre lies "
        f"within {gamma:.4g} deg of its axis and turns the next by at most twice that, "
        "proved by interval branch and bound on the face angles (no search)."
    )
