r"""The explicit optimum of problem (17) without active obstacles, in one place.

Every rod points along ``u = S_t/|S_t|`` and the lengths solve a small
isotonic problem (:func:`rod_lengths`). With equal weights ``k`` every rod has
the length ``L = clip(|S_t| / (n + k), ls_min, ls_max)`` and the rod rows'
multipliers are explicit (:func:`equal_weight_chains`, vectorised over many
targets); with ``|S_t| < n ls_min`` the optimum folds (:func:`folded_chains`).
:class:`~vgt.planning.PaperProblem`, the structured solver and the batch
solver all take their closed forms from here.

Shapes: ``K`` targets, ``n`` rods; lengths in the problem's unit.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "equal_weight_chains",
    "equal_weight_length",
    "fold_basis",
    "folded_chains",
    "rod_lengths",
    "straight_multipliers",
]


def rod_lengths(dist: float, weights: np.ndarray, rod_min: float, rod_max: float) -> np.ndarray:
    r"""Optimal rod lengths, shape (n,), of the straight chain towards a target at ``dist``.

    They minimise ``(dist - sum ls)^2 + sum k_i ls_i^2`` subject to
    ``ls_min <= ls_1 <= ... <= ls_n <= ls_max``. With ``t = dist - sum ls``
    (the reach deficit) this is, for fixed ``t``, a weighted isotonic
    regression of ``t / k_i`` with weights ``k_i``, clipped to the bounds;
    pooling adjacent violators gives ``ls_i(t) = clip(c_i t, ls_min, ls_max)``
    with ``c_i = |B| / sum_{j in B} k_j`` over the block ``B`` holding ``i``
    (independent of ``t``), and ``t`` solves the piecewise-linear, strictly
    increasing ``t + sum_i ls_i(t) = dist`` exactly. Needs every ``k_i > 0``.
    """
    n = len(weights)
    blocks: list[list[float]] = []  # [sum of k, count], block means nondecreasing
    for ki in weights:
        blocks.append([float(ki), 1.0])
        while len(blocks) > 1 and blocks[-2][1] / blocks[-2][0] > blocks[-1][1] / blocks[-1][0]:
            ks, cnt = blocks.pop()
            blocks[-1][0] += ks
            blocks[-1][1] += cnt
    c = np.concatenate([np.full(int(cnt), cnt / ks) for ks, cnt in blocks])

    def lengths(t: np.ndarray) -> np.ndarray:
        return np.clip(np.multiply.outer(t, c), rod_min, rod_max)

    breaks = np.unique(np.concatenate([[0.0], rod_min / c, rod_max / c]))
    phi = breaks + lengths(breaks).sum(axis=-1)
    j = int(np.searchsorted(phi, dist, side="right")) - 1
    if j == len(breaks) - 1:  # every rod at ls_max
        t = dist - n * rod_max
    else:
        t = breaks[j] + (dist - phi[j]) * (breaks[j + 1] - breaks[j]) / (phi[j + 1] - phi[j])
    return lengths(np.asarray(t))


def equal_weight_length(dist, n: int, rod_min: float, rod_max: float, k0: float):
    """Common rod length ``L`` and the rod force factor ``c`` for equal weights ``k0``.

    ``L = clip(dist / (n + k0), ls_min, ls_max)`` and ``c = k0 - (dist - n L) / L``
    (every rod's stationarity multiplier; the ordering multipliers are linear
    in the rod number). ``dist`` is a float or an array, shape (K,); so are
    ``L`` and ``c``.
    """
    L = np.minimum(np.maximum(dist / (n + k0), rod_min), rod_max)
    return L, k0 - (dist - n * L) / L


def straight_multipliers(c, n: int) -> np.ndarray:
    """Rod-row multipliers, shape (..., n + 1), of the straight equal-weight chain.

    Rows ``rod_max[n]``, ``rod_min[1]``, then ``order[i, i+1]``: with the rod
    force factor ``c`` of :func:`equal_weight_length` (float or shape (K,)),
    ``mu = n c`` if ``c > 0`` else 0 and the rows are ``mu - n c``, ``mu`` and
    ``mu - c i``.
    """
    c = np.asarray(c, dtype=float)[..., None]
    mu = np.where(c > 0, n * c, 0.0)
    return np.concatenate([mu - n * c, mu, mu - c * np.arange(1.0, n)], axis=-1)


def equal_weight_chains(
    targets: np.ndarray, n: int, rod_min: float, rod_max: float, k0: float, m: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The closed-form optima of problem (17) without obstacles, equal weights ``k0 > 0``.

    Parameters
    ----------
    targets : ndarray, shape (K, 3)
    n : int
    rod_min, rod_max : float
    k0 : float
    m : int
        Number of constraint rows (``n + 1 + n * n_spheres``); obstacle rows get 0.

    Returns
    -------
    applies : ndarray of bool, shape (K,)
        False for a target at the base (no direction), where ``x`` is meaningless.
    x : ndarray, shape (K, n, 3)
        Node positions: straight chains, or :func:`folded_chains` where
        ``|S_t| < n ls_min`` (n >= 2).
    lam : ndarray, shape (K, m)
        Multipliers of every row.
    """
    K = len(targets)
    dist = np.sqrt(np.einsum("ij,ij->i", targets, targets))
    applies = dist > 0
    u = targets / np.where(applies, dist, 1.0)[:, None]
    L, c = equal_weight_length(dist, n, rod_min, rod_max, k0)
    i = np.arange(1.0, n + 1.0)
    x = (L[:, None] * i)[:, :, None] * u[:, None, :]
    lam = np.zeros((K, m))
    lam[:, : n + 1] = straight_multipliers(c, n)
    fold = applies & (dist < n * rod_min) if n > 1 else np.zeros(K, dtype=bool)
    if fold.any():
        x[fold], lam[fold, : n + 1] = folded_chains(targets[fold], n, rod_min, k0)
    return applies, x, lam


def folded_chains(
    targets: np.ndarray, n: int, rod_min: float, k0: float
) -> tuple[np.ndarray, np.ndarray]:
    r"""Equal weights, ``0 < |S_t| < n ls_min``, ``n >= 2``: folded chains reaching ``S_t``.

    ``f >= k n ls_min^2`` for every feasible chain, with equality iff every rod
    has length ``ls_min`` and ``O_n = S_t``. One such chain (the optimum is
    not unique): rods ``D_i = a u + h (cos(2 pi i/n) v_1 + sin(2 pi i/n) v_2)``
    with ``a = |S_t|/n``, ``h = sqrt(ls_min^2 - a^2)`` (a helix whose
    perpendicular parts sum to zero). Multipliers: ``c_i = k``, so
    ``lambda_{g2} = n k``, ``nu_i = (n - i) k``, ``lambda_{g1} = 0``.

    Returns
    -------
    x : ndarray, shape (K, n, 3)
    lam_rod : ndarray, shape (K, n + 1)
        Multipliers of the rod rows.
    """
    dist = np.sqrt(np.einsum("ij,ij->i", targets, targets))
    u, a = targets / dist[:, None], dist / n
    h = np.sqrt(np.maximum(rod_min**2 - a * a, 0.0))
    v1, v2 = fold_basis(u)
    ang = 2.0 * np.pi * np.arange(1, n + 1) / n
    D = a[:, None, None] * u[:, None, :] + h[:, None, None] * (
        np.cos(ang)[None, :, None] * v1[:, None, :] + np.sin(ang)[None, :, None] * v2[:, None, :]
    )
    x = np.cumsum(D, axis=1)
    x[:, -1] = targets  # exact in exact arithmetic; remove the round-off
    lam = np.zeros((len(targets), n + 1))
    lam[:, 1] = n * k0
    lam[:, 2:] = k0 * (n - np.arange(1, n))
    return x, lam


def fold_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors, shape (..., 3) each, completing unit ``u``, shape (..., 3), to a frame."""
    helper = np.where(np.abs(u[..., 2:3]) < 0.9, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    v1 = np.cross(u, helper)
    v1 /= np.linalg.norm(v1, axis=-1, keepdims=True)
    return v1, np.cross(u, v1)
