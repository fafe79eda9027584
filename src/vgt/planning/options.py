"""The options of :func:`vgt.plan`: one typed, frozen object per method.

- :class:`DefaultOptions` -- ``method="default"``, the physically valid
  planner (``solver="structured"``, the structured SQP, or ``"slsqp"``);
- :class:`PaperOptions` -- ``method="paper"``, the paper's problem (17)
  (``solver="sqp"``, its Algorithm 1, or ``"fast"``, the structured solver).

Each validates itself on construction and raises
:class:`~vgt.errors.InputError` naming the field and the value. A field that
only one solver knows defaults to None (that solver's own default) and is an
error when given with the other solver: an option never switches the
algorithm. Keyword options of :func:`vgt.plan` become these objects
(:func:`method_options`), so ``vgt.plan(scene, t, solver="slsqp", ftol=1e-9)``
and ``vgt.plan(scene, t, options=DefaultOptions(solver="slsqp", ftol=1e-9))``
are the same plan.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from .._checks import check_array, check_flag, check_integer, check_real
from ..errors import InputError
from .result import FEASIBILITY_TOL

__all__ = ["DefaultOptions", "PaperOptions", "method_options"]


def _finite_tuple(name: str, value: Any, ndim: int) -> tuple:
    """``value`` as nested tuples of floats (hashable, immutable), after checking it is finite."""
    arr = check_array(value, name)
    if arr.ndim != ndim or (ndim == 2 and arr.shape[1] != 3) or arr.size == 0:
        shape = "(n, 3)" if ndim == 2 else "(k,)"
        raise InputError(name, f"array of shape {arr.shape}", f"expected shape {shape}")
    return tuple(map(tuple, arr.tolist())) if ndim == 2 else tuple(arr.tolist())


class _Options:
    """What :class:`DefaultOptions` and :class:`PaperOptions` share: solver-only fields."""

    #: The solvers, in order (the first is the default).
    SOLVERS: ClassVar[tuple[str, ...]]
    #: Solver -> its own fields (None unless given) and their defaults.
    ONLY: ClassVar[dict[str, dict[str, Any]]]
    #: What the method is called in messages.
    WHERE: ClassVar[str]

    solver: str

    def _check_solver_fields(self) -> None:
        if self.solver not in self.SOLVERS:
            raise InputError("solver", self.solver, f"expected one of {', '.join(self.SOLVERS)}")
        for other, names in self.ONLY.items():
            if other == self.solver:
                continue
            for name in names:
                if name not in self.ONLY[self.solver] and getattr(self, name) is not None:
                    raise InputError(
                        name,
                        getattr(self, name),
                        f'is an option of {self.WHERE} solver "{other}" only '
                        f'(solver is "{self.solver}")',
                    )


@dataclass(frozen=True)
class DefaultOptions(_Options):
    """Options of ``vgt.plan(..., method="default")``, the physically valid planner.

    Every field is optional; a field marked *structured* or *slsqp* belongs to
    that solver only (None: its default; given with the other solver it is an
    :class:`~vgt.errors.InputError`).

    Attributes
    ----------
    solver : {"structured", "slsqp"}
        ``"structured"`` (default): the proofs, then the structured SQP
        (``vgt.planning.physical.structured``), with the SLSQP planner as a
        last resort (``reference``). ``"slsqp"``: the proofs, then the SLSQP
        planner (``vgt.planning.physical.planner``). ``"auto"``, the old
        default's name, is accepted and stored as ``"structured"``. With
        ``[loads] actuator_force_max`` in the scene both planners have the
        force-limit rows; a structured answer that still overloads an
        actuator is handed to the SLSQP planner, seeded with it, whatever
        ``reference`` says; the message begins "The structured plan
        overloads ..." and ``diagnostics["force_fallback"]`` is True.
    max_iter : int >= 1, optional
        Iterations per solve (default 40 SQP iterations; SLSQP 200). Also
        the SLSQP fallback's when given.
    n_starts : int >= 1, optional
        Starts tried (default 4; SLSQP 6): the start, mid-stroke, then
        ``n_starts - 2`` seeded random ones.
    seed : int >= 0
        Seed of the random starts (0).
    margin : float, optional
        Extra clearance asked of the solver (length unit; default ``1e-6 * batten``).
    reach_tol : float > 0, optional
        Tip distance below which a reach solve counts as reaching (length
        unit; default ``1e-4 * batten``).
    start : array_like, shape (n, 3), optional
        Start actuators, instead of the scene's ``[planner] start``.
    time_limit : float >= 0
        Seconds after which no new start or strategy begins (30).
    warm_start : bool
        Try the rod model's optimum first when every obstacle is a sphere (True).
    kkt_tol : float >= 0, optional
        *structured*: KKT tolerance of the exact solves (1e-7, scaled units).
    screen_slack : float >= 0, optional
        *structured*: pairs farther than ``required + screen_slack * batten``
        from contact are not measured by the solver (0.5); the final check
        measures all.
    reference : bool, optional
        *structured*: run the SLSQP planner when the structured search ends
        without a plan and with no feasible configuration, with a feasible
        reach end at the target whose exact solve failed, or with a checked
        configuration whose solve did not converge (True); a search that only
        found feasible configurations short of the target answers
        ``"unreachable"`` itself (a local search, not a proof).
    homotopy_steps : int >= 0, optional
        *slsqp*: steps of the obstacle and target homotopies (5; 0: none).
    ftol : float > 0, optional
        *slsqp*: SLSQP's ``ftol`` (1e-10).
    screen : float >= 0, optional
        *slsqp*: give SLSQP only the pairs closer to contact than ``screen *
        batten`` (``inf``, default: every pair).
    free_path : bool, optional
        The free-path start (True): the chain laid along a path of free
        space to the target (``vgt.planning.physical.passage``). SLSQP tries
        it after its other starts; the structured search after its other
        starts when a reach solve ended against an obstacle.

    Raises
    ------
    InputError
        Naming the first bad field, or a field of the other solver.
    """

    SOLVERS: ClassVar[tuple[str, ...]] = ("structured", "slsqp")
    ONLY: ClassVar[dict[str, dict[str, Any]]] = {
        "structured": {
            "max_iter": 40,
            "n_starts": 4,
            "kkt_tol": 1e-7,
            "screen_slack": 0.5,
            "reference": True,
            "free_path": True,
        },
        "slsqp": {
            "max_iter": 200,
            "n_starts": 6,
            "homotopy_steps": 5,
            "ftol": 1e-10,
            "screen": math.inf,
            "free_path": True,
        },
    }
    WHERE: ClassVar[str] = 'method "default"'
    SHARED: ClassVar[tuple[str, ...]] = (
        "max_iter",
        "n_starts",
        "seed",
        "margin",
        "reach_tol",
        "start",
        "time_limit",
        "warm_start",
    )

    solver: str = "structured"
    max_iter: int | None = None
    n_starts: int | None = None
    seed: int = 0
    margin: float | None = None
    reach_tol: float | None = None
    start: tuple[tuple[float, float, float], ...] | None = None
    time_limit: float = 30.0
    warm_start: bool = True
    kkt_tol: float | None = None
    screen_slack: float | None = None
    reference: bool | None = None
    homotopy_steps: int | None = None
    ftol: float | None = None
    screen: float | None = None
    free_path: bool | None = None

    def __post_init__(self) -> None:
        if self.solver == "auto":
            object.__setattr__(self, "solver", "structured")
        self._check_solver_fields()
        for name in ("max_iter", "n_starts"):
            if getattr(self, name) is not None:
                check_integer(getattr(self, name), name, 1)
        check_integer(self.seed, "seed", 0)
        if self.homotopy_steps is not None:
            check_integer(self.homotopy_steps, "homotopy_steps", 0)
        if self.margin is not None:
            check_real(self.margin, "margin", finite=True)
        for name in ("reach_tol", "ftol"):
            if getattr(self, name) is not None:
                check_real(getattr(self, name), name, 0.0, strict=True)
        for name in ("time_limit", "kkt_tol", "screen_slack", "screen"):
            if getattr(self, name) is not None:
                check_real(getattr(self, name), name, 0.0)
        for name in ("warm_start", "reference", "free_path"):
            if getattr(self, name) is not None:
                check_flag(getattr(self, name), name)
        if self.start is not None:
            object.__setattr__(self, "start", _finite_tuple("start", self.start, 2))

    @cached_property
    def start_array(self) -> np.ndarray | None:
        """``start`` as a read-only array of shape (n, 3), or None.

        Read-only because options objects are cached and shared between plans.
        """
        if self.start is None:
            return None
        arr = np.array(self.start, dtype=float)
        arr.setflags(write=False)
        return arr

    @cached_property
    def structured(self) -> dict[str, Any]:
        """The options as the structured planner reads them (also for its proofs).

        Every field as given, None replaced by the structured solver's
        default; ``start`` an array (n, 3) or None.
        """
        return self._for("structured")

    @cached_property
    def slsqp(self) -> dict[str, Any]:
        """The options as the SLSQP planner reads them (also the structured planner's fallback).

        The shared fields as given and the SLSQP-only ones, None replaced by
        SLSQP's defaults; ``start`` an array (n, 3) or None.
        """
        return self._for("slsqp")

    def _for(self, solver: str) -> dict[str, Any]:
        own = self.ONLY[solver]
        out = {name: getattr(self, name) for name in (*self.SHARED, *own)}
        for name, default in own.items():
            if out[name] is None:
                out[name] = default
        out["start"] = self.start_array
        return out


@dataclass(frozen=True)
class PaperOptions(_Options):
    """Options of ``vgt.plan(..., method="paper")``, the paper's problem (17).

    A field marked *sqp* or *fast* belongs to that solver only (None: its
    default; given with the other solver it is an
    :class:`~vgt.errors.InputError`). The values are checked by the solvers'
    own rules (:func:`~vgt.planning.solve_paper_sqp`,
    :func:`~vgt.planning.solve_paper_fast`), whose parameters these are.

    Attributes
    ----------
    solver : {"sqp", "fast"}
        ``"sqp"`` (default): the paper's Algorithm 1; ``"fast"``: the
        structured solver with a KKT certificate.
    x0 : array_like, shape (3n,), optional
        Start (node positions), instead of the problem's straight start.
    max_iter : int >= 1, optional
        Iterations (Algorithm 1: 100; fast: 80 per interior-point run).
    lambda0 : float or array_like, shape (m,), optional
        *sqp*: initial multipliers (>= 0).
    eta, rho, sigma0, eps1, delta, max_backtracks, hessian_floor, hessian_safeguard, \
qp_solver, qp_options, second_order_correction, record_history : optional
        *sqp*: as :func:`~vgt.planning.solve_paper_sqp`.
    eps2 : float >= 0, optional
        *sqp*: bound on the sum of violations of the stopping test. Default
        ``0.1 * FEASIBILITY_TOL`` = 1e-7, tighter than the paper's 1e-5,
        so that a converged plan meets the success test (largest violation
        <= 1e-6).
    kkt_tol, sides, use_closed_form, use_single_contact : optional
        *fast*: as :func:`~vgt.planning.solve_paper_fast`.

    Raises
    ------
    InputError
        Naming the first bad field, or a field of the other solver.
    """

    SOLVERS: ClassVar[tuple[str, ...]] = ("sqp", "fast")
    ONLY: ClassVar[dict[str, dict[str, Any]]] = {
        "sqp": {
            "max_iter": 100,
            "lambda0": None,
            "eta": 0.1,
            "rho": 0.5,
            "sigma0": 0.8,
            "eps1": 1e-4,
            "eps2": 0.1 * FEASIBILITY_TOL,
            "delta": 0.05,
            "max_backtracks": 60,
            "hessian_floor": 1e-3,
            "hessian_safeguard": "abs_eig",
            "qp_solver": "daqp",
            "qp_options": None,
            "second_order_correction": False,
            "record_history": True,
        },
        "fast": {
            "max_iter": 80,
            "kkt_tol": 1e-9,
            "sides": 4,
            "use_closed_form": True,
            "use_single_contact": True,
        },
    }
    WHERE: ClassVar[str] = 'method "paper"'

    solver: str = "sqp"
    x0: tuple[float, ...] | None = None
    max_iter: int | None = None
    lambda0: float | tuple[float, ...] | None = None
    eta: float | None = None
    rho: float | None = None
    sigma0: float | None = None
    eps1: float | None = None
    eps2: float | None = None
    delta: float | None = None
    max_backtracks: int | None = None
    hessian_floor: float | None = None
    hessian_safeguard: str | None = None
    qp_solver: str | None = None
    qp_options: dict[str, Any] | None = field(default=None, hash=False)
    second_order_correction: bool | None = None
    record_history: bool | None = None
    kkt_tol: float | None = None
    sides: int | None = None
    use_closed_form: bool | None = None
    use_single_contact: bool | None = None

    def __post_init__(self) -> None:
        self._check_solver_fields()
        if self.x0 is not None:
            object.__setattr__(self, "x0", _finite_tuple("x0", np.ravel(self.x0), 1))
        if self.lambda0 is not None:
            lam = self.lambda0
            if isinstance(lam, numbers.Real):
                check_real(lam, "lambda0", 0.0)
                object.__setattr__(self, "lambda0", float(lam))
            else:
                arr = np.asarray(_finite_tuple("lambda0", lam, 1))
                if np.any(arr < 0):
                    raise InputError("lambda0", arr.tolist(), "expected numbers >= 0")
                object.__setattr__(self, "lambda0", tuple(arr.tolist()))
        if self.qp_options is not None and not isinstance(self.qp_options, dict):
            raise InputError("qp_options", self.qp_options, "expected a dict")
        kw = self.solver_kwargs
        if self.solver == "sqp":
            from .paper.sqp import _Options as SQPOptions

            SQPOptions.checked(**kw)
            check_flag(kw["second_order_correction"], "second_order_correction")
            check_flag(kw["record_history"], "record_history")
        else:
            from .paper.fast import _check_options

            _check_options(kw["kkt_tol"], kw["max_iter"], kw["sides"])
            check_flag(kw["use_closed_form"], "use_closed_form")
            check_flag(kw["use_single_contact"], "use_single_contact")

    @cached_property
    def solver_kwargs(self) -> dict[str, Any]:
        """The solver's keyword arguments but the start (``x0``, ``lambda0``), defaults filled."""
        names = [k for k in self.ONLY[self.solver] if k != "lambda0"]
        own = self.ONLY[self.solver]
        return {k: own[k] if getattr(self, k) is None else getattr(self, k) for k in names}

    @cached_property
    def problem_overrides(self) -> dict[str, Any]:
        """``x0`` and ``lambda0`` as the problem's start, when given."""
        out: dict[str, Any] = {}
        if self.x0 is not None:
            out["x0"] = np.array(self.x0)
        if self.lambda0 is not None:
            out["lambda0"] = (
                self.lambda0 if isinstance(self.lambda0, float) else np.array(self.lambda0)
            )
        return out


#: The options class of each method.
OPTIONS: dict[str, type[DefaultOptions] | type[PaperOptions]] = {
    "default": DefaultOptions,
    "paper": PaperOptions,
}

_CACHE: dict[tuple[str, tuple[tuple[str, type, Any], ...]], DefaultOptions | PaperOptions] = {}


def method_options(
    method: str, options: DefaultOptions | PaperOptions | None, legacy: dict[str, Any]
) -> DefaultOptions | PaperOptions:
    """The options object of ``method`` from ``options`` and keyword options ``legacy``.

    Keywords override the fields of ``options``. Options built from hashable
    keywords only are cached (an options object is immutable), so planning
    many targets with the same keywords validates them once.

    Raises
    ------
    InputError
        ``options`` of another method's class, a keyword no field of the
        method's options has, or a bad value.
    """
    cls = OPTIONS[method]
    if options is not None and not isinstance(options, cls):
        raise InputError(
            "options", type(options).__name__, f'expected {cls.__name__} for method "{method}"'
        )
    if not legacy:
        return cls() if options is None else options
    names = [f.name for f in dataclasses.fields(cls)]
    for name in legacy:
        if name not in names:
            known = ", ".join(names)
            why = f'unknown option of method "{method}" (known: {known})'
            raise InputError(name, legacy[name], why)
    if options is not None:
        return dataclasses.replace(options, **legacy)
    try:  # the type too: True == 1 == 1.0, but only True is a valid flag
        key = (method, tuple(sorted((k, type(v), v) for k, v in legacy.items())))
        hit = _CACHE.get(key)
    except TypeError:  # an unhashable value (an array): built every time
        return cls(**legacy)
    if hit is None:
        hit = _CACHE[key] = cls(**legacy)
        if len(_CACHE) > 256:
            _CACHE.pop(next(iter(_CACHE)))
    return hit
