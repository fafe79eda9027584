r"""One double-octahedral module: pose, inverse, forward, every assembly mode, Jacobian.

All functions take a :class:`~vgt.geometry.ModuleGeometry` and arrays with a
leading batch axis ``...``; nothing loops in Python over the batch. The pose,
inverse, forward and derivatives are thin validated wrappers of the compiled
kernels of :mod:`vgt.kernels` (the one source of those formulas), which loop
over the batch in C: the same call is the fast path for one module.
Conventions: ``docs/conventions.md``.

Submodules, one job each:

- ``vgt.module.pose``: the pose from face angles (middle nodes, middle
  plane, the mirror), actuator lengths, stroke checks;
- ``vgt.module.equations``: the closure equations and their derivatives;
- ``vgt.module.inverse_kinematics``: closed-form inverse, unreachable reasons;
- ``vgt.module.forward_kinematics``: Newton on the closure equations,
  branch continuation;
- ``vgt.module.assembly``: every assembly mode (half-angle elimination);
- ``vgt.module.derivatives``: the pose derivatives (the one derivative core).
"""

from __future__ import annotations

from .assembly import AssemblyModes, forward_all
from .derivatives import PoseDerivatives, jacobian, pose_derivatives
from .equations import closure, closure_jacobian, symmetric_angle
from .forward_kinematics import forward, forward_angles
from .inverse_kinematics import inverse, inverse_angles, unreachable_reason
from .pose import (
    MIRROR,
    PAIRS,
    ModulePose,
    actuator_lengths,
    cross3,
    middle_nodes,
    middle_plane,
    pose_from_angles,
    reflection_rotation,
    stroke_margin,
    stroke_violations,
)

__all__ = [
    "MIRROR",
    "PAIRS",
    "AssemblyModes",
    "ModulePose",
    "PoseDerivatives",
    "actuator_lengths",
    "closure",
    "closure_jacobian",
    "cross3",
    "forward",
    "forward_all",
    "forward_angles",
    "inverse",
    "inverse_angles",
    "jacobian",
    "middle_nodes",
    "middle_plane",
    "pose_derivatives",
    "pose_from_angles",
    "reflection_rotation",
    "stroke_margin",
    "stroke_violations",
    "symmetric_angle",
    "unreachable_reason",
]
