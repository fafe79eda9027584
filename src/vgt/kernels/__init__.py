"""Compiled kernels: the one source of the model's formulas (Cython, built ahead of use).

The bottom layer of the package, below the core (``vgt.geometry``,
``vgt.module``, ``vgt.chain``, ``vgt.truss``, which wrap it): nothing here
imports anything from ``vgt``. Each kernel is a pure function on C-contiguous
float64 arrays and the packed geometry vector ``p``
(:attr:`vgt.geometry.ModuleGeometry.packed`, layout ``P_*`` of
``vgt.kernels.kinematics``); it loops over the batch axis in C, writes into
arrays its caller allocated, and reports bad configurations with status codes,
never exceptions (the wrappers raise the library's typed errors).

The extension modules are compiled when the package is installed
(``pip install .``, ``pip install -e .``, or ``python setup.py build_ext
--inplace`` in a checkout): a C compiler and the Python headers are needed.

Modules:

- ``vgt.kernels.kinematics``: one module's closure equations, forward
  kinematics (Newton, continuation), closed-form inverse, pose and pose
  derivatives, exact pose second derivatives; a chain's forward kinematics,
  frames from nodes, tip Jacobian and world joints; each over a batch (wrapped
  by :mod:`vgt.module`, :mod:`vgt.chain`, :mod:`vgt.truss`, and for the
  planner's one configuration by ``vgt.planning.physical.chain_kernels``; the
  chain cores shared through ``kinematics.pxd``).
- ``vgt.kernels.paper``: the paper method's problem (17): KKT certificate,
  equal-weight closed form (one target and a batch), single-contact closed
  forms, and the chain's inverse kinematics with its stroke margin (on the
  cdef core of ``kinematics``, shared through ``kinematics.pxd``) (used by
  ``vgt.planning.paper.fast``, ``vgt.planning.paper.batch`` and
  ``vgt.plan``'s verdict).
- ``vgt.kernels.distance``: signed distances and gradients of points and
  segments to spheres, capsules and boxes given as packed parameter vectors,
  and every member x obstacle clearance of a configuration (wrapped by
  :mod:`vgt.distance`);
- ``vgt.kernels.check``: the physical check's from-scratch measurements of a
  configuration in one call (the cdef cores of ``kinematics`` and
  ``distance``, shared through their ``.pxd``) (used by
  ``vgt.planning.physical.check``);
- ``vgt.kernels.riccati``: the long chains' QP: the lifted QP written as an
  optimal-control QP (``ocp_qp``, ``set_slack_costs``, ``ocp_solution``) and
  its Mehrotra interior point whose Newton systems a Riccati recursion solves
  (``solve_ocp``) (used by ``vgt.planning.physical.lifted_qp``);
- ``vgt.kernels.dual_qp``: a dense strictly convex QP by the dual active-set
  method of Goldfarb and Idnani (``solve_qp``; its cdef core shared through
  ``dual_qp.pxd``) (used by ``vgt.planning.physical.structured_sqp``);
- ``vgt.kernels.sqp_terms``: the structured SQP's terms of one iteration
  (linearisation, merit, KKT residual, convexification, the Lagrangian's
  weights, the elastic QP and its dual active-set step, minimum-norm least
  squares; cdef cores shared through ``sqp_terms.pxd``) (used by
  ``vgt.planning.physical.structured_sqp``);
- ``vgt.kernels.chain_terms``: the structured planner's chain terms: world
  frame rates, tip, normal and joint Jacobians, clearance rows and the
  weighted Hessian of tip, normal and point terms (its cdef core shared
  through ``chain_terms.pxd``);
- ``vgt.kernels.clearance``: the member x obstacle screen of a configuration
  and the curvature of weighted clearances (on the cdef cores of
  ``distance`` and ``chain_terms``; its own shared through ``clearance.pxd``)
  (both used by ``vgt.planning.physical.compiled_model``);
- ``vgt.kernels.chain_point``: the structured planner's passes over one
  configuration (values, rates, second derivatives) as the tuples the SQP
  kernels pass on, chaining the cores of ``kinematics``, ``chain_terms`` and
  ``clearance`` (used by ``vgt.planning.physical.compiled_model``);
- ``vgt.kernels.polish``: the tip polish after an exact solve (Gauss-Newton
  on the tip, on ``chain_point`` and ``sqp_terms``' least squares) (used by
  ``vgt.planning.physical.compiled_model``);
- ``vgt.kernels.lifted``: the structured SQP's QP of long chains lifted to the
  module frames: its Hessian's COO triplets and CSR rows
  (``lifted_qp_terms``, ``lifted_iteration_terms``) and the banded matrices of
  its convexification (``banded_matrix``) (on the cdef cores of
  ``chain_terms``, ``clearance`` and ``sqp_terms``) (used by
  ``vgt.planning.physical.lifted_qp``);
- ``vgt.kernels.self_clearance``: the arm against itself: member x member
  distances between modules two or more apart, with an exact bounding-ball
  screen (a sort and sweep over the modules), every pair within a threshold
  and the exact least one (used by ``vgt.planning.physical.check``), and the
  servo's screened self rows (``screened_rows``, ``pair_reach``: each pair of
  modules screened by a bound from the sub-chain between them);
- ``vgt.kernels.servo``: the real-time servo's tick: the data of its QP
  (tip and normal tasks, bounds with the stroke's braking room, the
  dampers' right-hand sides) and the command and its status after the solve
  (used by ``vgt.motion.servo``);
- ``vgt.kernels.motion``: motion planning's time-optimal path
  parameterisation (TOPP-RA: controllable sets by exact Fourier-Motzkin
  projection of each stage's polygon, then the greedy forward pass) and the
  dense rate check of a timed path (used by ``vgt.motion.path_timing``), and the
  capped margins of many configurations in one call (used by
  ``vgt.maps.forward``'s batch screen);
- ``vgt.kernels.detour``: the detour search: a configuration's margin to the
  obstacles and to itself, the continuous certificate of a straight move in
  actuator space, RRT-Connect with shortcuts and pulls on them, and the
  capped margins with their Jacobians at many configurations (on the cdef
  cores of ``kinematics``, ``distance``, ``self_clearance``, ``clearance``
  and ``chain_terms``) (used by ``vgt.motion.detour`` and
  ``vgt.motion.margin_jacobian``).
"""

import importlib
from types import ModuleType
from typing import TYPE_CHECKING

#: The compiled modules (setup.py's ``KERNELS``).
MODULES = (
    "kinematics", "paper", "distance", "check", "riccati", "chain_terms", "clearance",
    "chain_point", "dual_qp", "sqp_terms", "polish", "lifted", "self_clearance", "servo",
    "motion", "detour",
)  # fmt: skip

if TYPE_CHECKING:
    from . import (
        chain_point,
        chain_terms,
        check,
        clearance,
        detour,
        distance,
        dual_qp,
        kinematics,
        lifted,
        motion,
        paper,
        polish,
        riccati,
        self_clearance,
        servo,
        sqp_terms,
    )


def __getattr__(name: str) -> ModuleType:
    """Import the extension module ``name`` on first access (PEP 562).

    ``import vgt`` loads no kernel: each loads when first used (a proof
    answers before any does), and the ones on scipy's BLAS (``clearance``,
    ``sqp_terms`` and those on them) bring scipy.linalg with them only then.
    """
    if name not in MODULES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    try:
        return importlib.import_module(f"{__name__}.{name}")
    except ImportError as err:  # a checkout whose extensions were never built
        raise ImportError(
            f"vgt.kernels.{name} is not compiled: install the package (pip install . or pip "
            "install -e .) or build it in place (python setup.py build_ext --inplace); a C "
            "compiler and the Python headers are needed"
        ) from err


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(MODULES))


__all__ = [
    "MODULES",
    "chain_point",
    "chain_terms",
    "check",
    "clearance",
    "detour",
    "distance",
    "dual_qp",
    "kinematics",
    "lifted",
    "motion",
    "paper",
    "polish",
    "riccati",
    "self_clearance",
    "servo",
    "sqp_terms",
]
