"""Obstacle shapes: sphere, capsule and box, validated at construction.

Each shape carries its own behaviour, so no caller switches on its kind:

- ``point_distance(points)`` and ``segment_distance(a, b)``: signed distances
  and gradients (:mod:`vgt.distance`; the built-in shapes' ``point_kernel`` /
  ``segment_kernel`` are its compiled closed forms, a class with kernels of
  its own is measured by them);
- ``grown(delta)``: a copy grown by ``delta`` (shrunk for ``delta < 0``);
- ``scaled(factor)``: a copy scaled about its centre;
- ``bounds()``: the axis-aligned bounding box, shape (2, 3);
- ``to_dict()``: the scene-file (TOML) table, read back by
  :func:`obstacle_from_dict`;
- value equality and hashing (equal data, equal obstacles).
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from . import distance as _distance
from ._checks import check_array, check_number
from ._values import ValueObject, hashable
from .errors import InputError

__all__ = ["OBSTACLE_TYPES", "Box", "Capsule", "Obstacle", "Sphere", "obstacle_from_dict"]

#: Every obstacle class by its scene-file ``type``.
OBSTACLE_TYPES: dict[str, type[Obstacle]] = {}


def _vec3(value: Any, name: str) -> np.ndarray:
    arr = check_array(value, name, (3,))
    if arr.shape != (3,):
        raise InputError(name, f"array of shape {arr.shape}", "expected 3 numbers")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


def _positive(value: Any, name: str) -> float:
    try:
        v = check_number(value, name)
    except InputError as err:
        raise InputError(name, value, "must be a finite number > 0") from err
    if v <= 0:
        raise InputError(name, value, "must be a finite number > 0")
    return v


def _register(cls: type[Obstacle]) -> type[Obstacle]:
    OBSTACLE_TYPES[cls.kind] = cls
    return cls


class Obstacle(ValueObject, abc.ABC):
    """Base of the obstacle shapes (frozen dataclasses with value equality)."""

    #: The scene-file ``type`` of the shape.
    kind: ClassVar[str]
    #: Keys of :meth:`to_dict` that may be left out of a scene-file table.
    optional_keys: ClassVar[frozenset[str]] = frozenset()
    #: Structure-of-arrays kernel ``f(shape, P (3, m)) -> (dist (m,), grad (3, m))``.
    point_kernel: ClassVar[Callable]
    #: Kernel ``f(shape, A, B (3, m)) -> (dist (m,), grad (3, m), t (m,))``.
    segment_kernel: ClassVar[Callable]

    def point_distance(self, points: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance from ``points`` (..., 3) and its gradient (see :mod:`vgt.distance`)."""
        return _distance.point_distance(self, points)

    def segment_distance(
        self, a: ArrayLike, b: ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Signed distance of segments ``a``-``b`` (..., 3) and its end-point gradients."""
        return _distance.segment_distance(self, a, b)

    def to_dict(self) -> dict[str, Any]:
        """The scene-file table: ``{"type": kind, <field>: number or nested list}``."""
        out: dict[str, Any] = {"type": self.kind}
        for f in fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            out[f.name] = value.tolist() if isinstance(value, np.ndarray) else float(value)
        return out

    @abc.abstractmethod
    def grown(self, delta: float) -> Obstacle:
        """A copy grown by ``delta`` (length unit), shrunk for ``delta < 0``.

        Raises
        ------
        InputError
            If the shrunk shape would vanish.
        """

    @abc.abstractmethod
    def scaled(self, factor: float) -> Obstacle:
        """A copy scaled by ``factor > 0`` about its centre."""

    @abc.abstractmethod
    def bounds(self) -> np.ndarray:
        """Axis-aligned bounding box ``[lo, hi]``, shape (2, 3), world frame."""

    @abc.abstractmethod
    def surface_grids(self, resolution: int = 24) -> list[np.ndarray]:
        """The surface as parametric grids, each shape (3, u, v), world frame (for drawing)."""

    def as_sphere(self) -> Sphere | None:
        """The shape as a :class:`Sphere` if it is one (the paper's model knows no other)."""
        return None

    def _grown_radius(self, delta: float) -> float:
        r = self.radius + check_number(delta, "delta")  # type: ignore[attr-defined]
        if r <= 0:
            raise InputError(
                "delta", delta, f"would make the {self.kind}'s radius {r:g} <= 0 (it vanishes)"
            )
        return r


def _sphere_grid(center: np.ndarray, radius: float, n: int) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2))
    unit = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    return center[:, None, None] + radius * unit


def _check_factor(factor: Any) -> float:
    f = check_number(factor, "factor")
    if f <= 0:
        raise InputError("factor", factor, "must be > 0")
    return f


@_register
@dataclass(frozen=True, eq=False)
class Sphere(Obstacle):
    """Ball of ``radius`` about ``center`` (shape (3,))."""

    center: np.ndarray
    radius: float

    kind = "sphere"
    point_kernel = staticmethod(_distance.sphere_point)
    segment_kernel = staticmethod(_distance.sphere_segment)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "center"))
        object.__setattr__(self, "radius", _positive(self.radius, "radius"))

    def grown(self, delta: float) -> Sphere:
        """The ball of radius ``radius + delta`` (exactly the points within ``delta``)."""
        return Sphere(self.center, self._grown_radius(delta))

    def scaled(self, factor: float) -> Sphere:
        """The ball of radius ``factor * radius`` about the same centre."""
        return Sphere(self.center, _check_factor(factor) * self.radius)

    def bounds(self) -> np.ndarray:
        """``[center - radius, center + radius]``, shape (2, 3)."""
        return np.stack([self.center - self.radius, self.center + self.radius])

    def surface_grids(self, resolution: int = 24) -> list[np.ndarray]:
        """One longitude-latitude grid, shape (3, resolution // 2, resolution)."""
        return [_sphere_grid(self.center, self.radius, resolution)]

    def as_sphere(self) -> Sphere:
        """The sphere itself."""
        return self


@_register
@dataclass(frozen=True, eq=False)
class Capsule(Obstacle):
    """Points within ``radius`` of the segment ``a``-``b`` (each shape (3,))."""

    a: np.ndarray
    b: np.ndarray
    radius: float

    kind = "capsule"
    point_kernel = staticmethod(_distance.capsule_point)
    segment_kernel = staticmethod(_distance.capsule_segment)

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _vec3(self.a, "a"))
        object.__setattr__(self, "b", _vec3(self.b, "b"))
        object.__setattr__(self, "radius", _positive(self.radius, "radius"))

    def grown(self, delta: float) -> Capsule:
        """The capsule of radius ``radius + delta`` (exactly the points within ``delta``)."""
        return Capsule(self.a, self.b, self._grown_radius(delta))

    def scaled(self, factor: float) -> Capsule:
        """Axis and radius scaled by ``factor`` about the axis' midpoint."""
        f = _check_factor(factor)
        c, h = 0.5 * (self.a + self.b), 0.5 * (self.b - self.a)
        return Capsule(c - f * h, c + f * h, f * self.radius)

    def bounds(self) -> np.ndarray:
        """The end points' box widened by ``radius``, shape (2, 3)."""
        ends = np.stack([self.a, self.b])
        return np.stack([ends.min(axis=0) - self.radius, ends.max(axis=0) + self.radius])

    def surface_grids(self, resolution: int = 24) -> list[np.ndarray]:
        """Two end spheres and the cylinder between them."""
        caps = [_sphere_grid(c, self.radius, max(4, 2 * resolution // 3)) for c in (self.a, self.b)]
        axis = self.b - self.a
        u = axis / (np.linalg.norm(axis) or 1.0)
        e1 = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        th, t = np.meshgrid(np.linspace(0, 2 * np.pi, resolution), [0.0, 1.0])
        ring = e1[:, None, None] * np.cos(th) + e2[:, None, None] * np.sin(th)
        tube = self.a[:, None, None] + axis[:, None, None] * t + self.radius * ring
        return [*caps, tube]


@_register
@dataclass(frozen=True, eq=False)
class Box(Obstacle):
    """Oriented box: ``center`` (3,), ``half_extents`` (3,) > 0, ``rotation`` (3, 3).

    ``rotation`` maps box-frame coordinates to world coordinates; it must be a
    proper rotation (orthonormal, determinant +1) to 1e-6.
    """

    center: np.ndarray
    half_extents: np.ndarray
    rotation: np.ndarray = None  # type: ignore[assignment]

    kind = "box"
    optional_keys = frozenset({"rotation"})
    point_kernel = staticmethod(_distance.box_point)
    segment_kernel = staticmethod(_distance.box_segment)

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

    def __eq__(self, other: object) -> bool:
        """Same centre and half extents; rotations equal to 1e-12.

        The constructor projects ``rotation`` onto the nearest rotation, which
        moves its last bits each time: a box rebuilt from its own data (a
        copy, a scene file written and read) is equal to it.
        """
        if type(other) is not type(self):
            return NotImplemented
        return (
            np.array_equal(self.center, other.center)
            and np.array_equal(self.half_extents, other.half_extents)
            and np.allclose(self.rotation, other.rotation, rtol=0.0, atol=1e-12)
        )

    def __hash__(self) -> int:
        """Hash of the centre and half extents (equal boxes hash equal)."""
        return hash(("Box", hashable(self.center), hashable(self.half_extents)))

    def grown(self, delta: float) -> Box:
        """The box with every half extent plus ``delta``.

        Shrinking (``delta < 0``) gives exactly the points at depth
        ``>= -delta``; growing gives the smallest box that holds every point
        within ``delta`` (the exact set has rounded edges: this one is larger).
        """
        half = self.half_extents + check_number(delta, "delta")
        if np.any(half <= 0):
            raise InputError(
                "delta", delta, f"would make the box's half extents {half.tolist()} <= 0"
            )
        return Box(self.center, half, self.rotation)

    def scaled(self, factor: float) -> Box:
        """The box with half extents scaled by ``factor``, same centre and rotation."""
        return Box(self.center, _check_factor(factor) * self.half_extents, self.rotation)

    def bounds(self) -> np.ndarray:
        """``center -+ |rotation| @ half_extents``, shape (2, 3)."""
        reach = np.abs(self.rotation) @ self.half_extents
        return np.stack([self.center - reach, self.center + reach])

    def surface_grids(self, resolution: int = 24) -> list[np.ndarray]:
        """The six faces, each a 2 x 2 grid of its corners."""
        grids = []
        for axis in range(3):
            for side in (-1.0, 1.0):
                a, b = [k for k in range(3) if k != axis]
                local = np.zeros((3, 2, 2))
                local[axis] = side
                local[a], local[b] = np.meshgrid([-1.0, 1.0], [-1.0, 1.0])
                local *= self.half_extents[:, None, None]
                grids.append(
                    self.center[:, None, None] + np.einsum("ij,juv->iuv", self.rotation, local)
                )
        return grids


def obstacle_from_dict(table: Mapping[str, Any]) -> Obstacle:
    """The obstacle of a scene-file table ``{"type": ..., <fields>}`` (the inverse of ``to_dict``).

    Raises
    ------
    InputError
        For an unknown ``type``, an unknown or missing key (``name`` is the
        key), or a bad value.
    """
    if "type" not in table:
        raise InputError("type", None, "missing required key")
    kind = table["type"]
    cls = OBSTACLE_TYPES.get(kind) if isinstance(kind, str) else None
    if cls is None:
        expected = ", ".join(f'"{k}"' for k in OBSTACLE_TYPES)
        raise InputError("type", kind, f"expected one of {expected}")
    keys = [f.name for f in fields(cls)]  # type: ignore[arg-type]
    allowed = {"type", *keys}
    for key in table:
        if key not in allowed:
            raise InputError(
                key, table[key], f"unknown key (allowed: {', '.join(sorted(allowed))})"
            )
    for key in keys:
        if key not in table and key not in cls.optional_keys:
            raise InputError(key, None, "missing required key")
    return cls(**{k: table[k] for k in keys if k in table})
