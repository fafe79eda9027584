"""Parameters of one double-octahedral module, validated once, and derived constants.

Conventions (``docs/conventions.md``): the module's local frame has its
origin at the centre ``O0`` of the bottom triangle and its ``x`` axis along the
bottom normal ``n0`` pointing into the module; the bottom triangle lies in the
plane ``x = 0``. Side ``i`` has midpoint ``M_i``; vertex ``V_i = -2 M_i`` is
opposite side ``i``; middle node ``G_i`` turns about side ``i``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import kernels
from ._checks import check_number
from .errors import GeometryError

__all__ = ["N0", "ModuleGeometry"]

N0 = np.array([1.0, 0.0, 0.0])
"""Bottom normal of a module in its local frame, shape (3,)."""


@dataclass(frozen=True)
class ModuleGeometry:
    """Fixed member lengths and actuator stroke of one module.

    Parameters
    ----------
    batten : float
        ``l0``, length of the six battens (bottom and top triangles).
    longeron : float
        ``l``, length of the twelve longerons; must exceed ``batten / 2``.
    joint_offset : float
        ``s``, thickness of the middle plane (offset between the bottom-half
        and top-half middle joints), ``>= 0``.
    actuator_min, actuator_max : float
        Stroke of every actuator, ``0 < actuator_min < actuator_max``.

    Attributes
    ----------
    r, N : float
        Inradius ``l0 / (2 sqrt 3)`` of the batten triangle and radius
        ``sqrt(l^2 - l0^2 / 4)`` of the middle nodes' circles.
    midpoints, inward, vertices : array, shape (3, 3)
        ``M_i``, ``e_i`` and ``V_i`` (row ``i``), read-only.
    packed : array, shape (vgt.kernels.kinematics.PARAM_SIZE,)
        Every constant the compiled kernels read, at the offsets ``P_*`` of
        ``vgt.kernels.kinematics`` (read-only; built on first use, which loads
        that kernel).

    Raises
    ------
    GeometryError
        Naming the field and its value, for NaN/inf, non-positive lengths,
        ``longeron <= batten / 2`` or ``actuator_min >= actuator_max``.
    """

    batten: float
    longeron: float
    joint_offset: float
    actuator_min: float
    actuator_max: float
    # derived constants, filled in __post_init__
    r: float = field(init=False, repr=False)
    N: float = field(init=False, repr=False)
    midpoints: np.ndarray = field(init=False, repr=False, compare=False)
    inward: np.ndarray = field(init=False, repr=False, compare=False)
    vertices: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("batten", "longeron", "joint_offset", "actuator_min", "actuator_max"):
            value = check_number(getattr(self, name), name, GeometryError)
            if name == "joint_offset":
                if value < 0:
                    raise GeometryError(name, value, "must be >= 0")
            elif value <= 0:
                raise GeometryError(name, value, "must be > 0")
            object.__setattr__(self, name, value)
        if self.longeron <= self.batten / 2:
            raise GeometryError(
                "longeron", self.longeron, f"must exceed batten / 2 = {self.batten / 2:g}"
            )
        if self.actuator_min >= self.actuator_max:
            raise GeometryError(
                "actuator_min",
                self.actuator_min,
                f"must be below actuator_max = {self.actuator_max:g}",
            )
        l0, l = self.batten, self.longeron
        r = l0 / (2.0 * math.sqrt(3.0))
        mid = np.array([[0.0, -r, 0.0], [0.0, r / 2, -l0 / 4], [0.0, r / 2, l0 / 4]])
        for arr in (mid,):
            arr.setflags(write=False)
        inward = -mid / r
        verts = -2.0 * mid
        inward.setflags(write=False)
        verts.setflags(write=False)
        object.__setattr__(self, "r", r)
        object.__setattr__(self, "N", math.sqrt(l * l - l0 * l0 / 4.0))
        object.__setattr__(self, "midpoints", mid)
        object.__setattr__(self, "inward", inward)
        object.__setattr__(self, "vertices", verts)

    @cached_property
    def packed(self) -> np.ndarray:
        """The kernels' parameter vector (see the class's attributes), built once."""
        _k = kernels.kinematics

        packed = np.empty(_k.PARAM_SIZE)
        packed[_k.P_N], packed[_k.P_R] = self.N, self.r
        packed[_k.P_BATTEN], packed[_k.P_LONGERON] = self.batten, self.longeron
        packed[_k.P_OFFSET] = self.joint_offset
        packed[_k.P_MID : _k.P_MID + 9] = self.midpoints.ravel()
        packed[_k.P_INWARD : _k.P_INWARD + 9] = self.inward.ravel()
        packed[_k.P_VERT : _k.P_VERT + 9] = self.vertices.ravel()
        packed.setflags(write=False)
        return packed

    @property
    def stroke(self) -> tuple[float, float]:
        """``(actuator_min, actuator_max)``."""
        return (self.actuator_min, self.actuator_max)

    def with_stroke(self, actuator_min: float, actuator_max: float) -> ModuleGeometry:
        """Return a copy with another actuator stroke."""
        return ModuleGeometry(
            self.batten, self.longeron, self.joint_offset, actuator_min, actuator_max
        )
