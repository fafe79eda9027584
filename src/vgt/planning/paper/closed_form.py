r"""The explicit optimum of problem (17) without active obstacles, for any weights.

Every rod points along ``u = S_t/|S_t|`` and the lengths solve a small
isotonic problem (:func:`rod_lengths`), used by
:meth:`~vgt.planning.PaperProblem.closed_form_optimum`. With equal weights
``k`` every rod has the length ``L = clip(|S_t| / (n + k), ls_min, ls_max)``,
the rod rows' multipliers are explicit and with ``|S_t| < n ls_min`` the
optimum folds: those closed forms are compiled (``vgt.kernels.paper``,
``equal_weight_closed_form``), for the structured and the batch solver.

Lengths in the problem's unit.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rod_lengths"]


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
