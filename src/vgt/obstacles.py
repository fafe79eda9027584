"""Obstacle shapes: sphere, capsule and box, validated at construction.

Distances and their gradients (to points and to segments) live in
:mod:`vgt.distance`; the shapes here only hold and check their data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import check_array
from .errors import InputError

__all__ = ["Box", "Capsule", "Obstacle", "Sphere"]


def _vec3(value, name: str) -> np.ndarray:
    arr = check_array(value, name, (3,))
    if arr.shape != (3,):
        raise InputError(name, f"array of shape {arr.shape}", "expected 3 numbers")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


def _positive(value, name: str, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as err:
        raise InputError(name, value, "expected a number") from err
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise InputError(name, value, "must be a finite number > 0")
    return v


@dataclass(frozen=True)
class Sphere:
    """Ball of ``radius`` about ``center`` (shape (3,))."""

    center: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "center"))
        object.__setattr__(self, "radius", _positive(self.radius, "radius"))

    kind = "sphere"


@dataclass(frozen=True)
class Capsule:
    """Points within ``radius`` of the segment ``a``-``b`` (each shape (3,))."""

    a: np.ndarray
    b: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _vec3(self.a, "a"))
        object.__setattr__(self, "b", _vec3(self.b, "b"))
        object.__setattr__(self, "radius", _positive(self.radius, "radius"))

    kind = "capsule"


@dataclass(frozen=True)
class Box:
    """Oriented box: ``center`` (3,), ``half_extents`` (3,) > 0, ``rotation`` (3, 3).

    ``rotation`` maps box-frame coordinates to world coordinates; it must be a
    proper rotation (orthonormal, determinant +1) to 1e-6.
    """

    center: np.ndarray
    half_extents: np.ndarray
    rotation: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "center"))
        half = _vec3(self.half_extents, "half_extents")
        if np.any(half <= 0):
            raise InputError("half_extents", half.tolist(), "every half extent must be > 0")
        object.__setattr__(self, "half_extents", half)
        rot = np.eye(3) if self.rotation is None else check_array(self.rotation, "rotation")
        if rot.shape != (3, 3):
            raise InputError("rotation", f"array of shape {rot.shape}", "expected a 3x3 matrix")
        if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
            raise InputError("rotation", rot.tolist(), "expected a proper rotation matrix")
        u, _, vt = np.linalg.svd(rot)  # nearest rotation: exact orthonormality for distances
        rot = u @ vt
        rot.setflags(write=False)
        object.__setattr__(self, "rotation", rot)

    kind = "box"


Obstacle = Sphere | Capsule | Box
