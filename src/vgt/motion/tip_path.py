"""A tip path: a polyline with an optional end-plate normal per vertex, by arc length."""

from __future__ import annotations

import numpy as np

from .._checks import check_array
from ..errors import InputError

__all__ = ["TipPath"]


class TipPath:
    """A polyline the tip follows, parameterised by arc length.

    Parameters
    ----------
    path : array, shape (k, 3) or (k, 6)
        Vertices (world frame, length unit), optionally followed by an
        end-plate normal per vertex (normalised here).

    Attributes
    ----------
    vertices : array, shape (k, 3)
    normals : array, shape (k, 3) or None
    arc : array, shape (k,)
        Arc length at each vertex, from 0.
    length : float
    """

    def __init__(self, path):
        arr = check_array(path, "path")
        if arr.ndim != 2 or arr.shape[1] not in (3, 6) or arr.shape[0] < 2:
            raise InputError(
                "path", f"array of shape {arr.shape}", "expected (k, 3) or (k, 6), k >= 2"
            )
        self.vertices = arr[:, :3].copy()
        self.normals = None
        if arr.shape[1] == 6:
            nrm = np.linalg.norm(arr[:, 3:], axis=1)
            if np.any(nrm <= 0):
                bad = int(np.argmin(nrm))
                raise InputError("path", arr[bad, 3:].tolist(), f"normal {bad + 1} is zero")
            self.normals = arr[:, 3:] / nrm[:, None]
        seg = np.linalg.norm(np.diff(self.vertices, axis=0), axis=1)
        if np.any(seg <= 0):
            bad = int(np.argmin(seg))
            raise InputError(
                "path", self.vertices[bad].tolist(), f"vertex {bad + 2} repeats vertex {bad + 1}"
            )
        self.arc = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.arc[-1])

    def _locate(self, sigma):
        sigma = np.clip(np.atleast_1d(np.asarray(sigma, dtype=float)), 0.0, self.length)
        i = np.clip(np.searchsorted(self.arc, sigma, side="right") - 1, 0, len(self.arc) - 2)
        u = (sigma - self.arc[i]) / (self.arc[i + 1] - self.arc[i])
        return i, u

    def point(self, sigma) -> np.ndarray:
        """Points at arc lengths ``sigma`` (m,), shape (m, 3)."""
        i, u = self._locate(sigma)
        v = self.vertices
        return v[i] + u[:, None] * (v[i + 1] - v[i])

    def normal(self, sigma) -> np.ndarray | None:
        """Unit normals at ``sigma`` (m,) interpolated along each edge, shape (m, 3); or None."""
        if self.normals is None:
            return None
        i, u = self._locate(sigma)
        nv = self.normals[i] + u[:, None] * (self.normals[i + 1] - self.normals[i])
        return nv / np.linalg.norm(nv, axis=1, keepdims=True)

    def closest(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Distance of points (m, 3) to the polyline and the arc length of the closest point.

        Returns
        -------
        distance, sigma : arrays, shape (m,)
        """
        p = np.atleast_2d(np.asarray(points, dtype=float))
        a, b = self.vertices[:-1], self.vertices[1:]
        ab = b - a
        u = np.einsum("mkc,kc->mk", p[:, None, :] - a[None], ab) / np.einsum("kc,kc->k", ab, ab)
        u = np.clip(u, 0.0, 1.0)
        foot = a[None] + u[..., None] * ab[None]
        d = np.linalg.norm(p[:, None, :] - foot, axis=-1)  # (m, k-1)
        j = np.argmin(d, axis=1)
        rows = np.arange(len(p))
        return d[rows, j], self.arc[j] + u[rows, j] * (self.arc[j + 1] - self.arc[j])
