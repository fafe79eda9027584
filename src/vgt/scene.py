"""Scenes: the arm, its limits, the paper's rod model, the planner's options, obstacles.

A scene is read from TOML (format in the README and docs/conventions.md) or built in
code. Every key is checked once, here; an unknown key, a missing required key
or a bad value raises :class:`~vgt.errors.SceneError` naming the dotted key.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import check_real
from ._values import ValueObject
from .errors import GeometryError, InputError, SceneError
from .geometry import ModuleGeometry
from .obstacles import Obstacle, Sphere, obstacle_from_dict
from .paper_data import PAPER_ROD_MAX, PAPER_ROD_MIN, PAPER_WEIGHT

__all__ = [
    "Loads",
    "MotionLimits",
    "PaperModel",
    "PlannerOptions",
    "Scene",
    "load_scene",
    "paper_example",
    "scene_from_dict",
    "scene_to_dict",
]

PAPER_BATTEN = 475.0
PAPER_LONGERON = 475.0
PAPER_OFFSET = 82.0


@dataclass(frozen=True, eq=False)
class PaperModel(ValueObject):
    """The paper's rod model (method ``"paper"``).

    Attributes
    ----------
    rod_min, rod_max : float
        Bounds on the rod length ``|O_i - O_{i-1}|`` (``lsmin``, ``lsmax``).
    weights : float or array, shape (n,)
        ``k_i`` of the objective ``|S_t - O_n|^2 + sum_i k_i ls_i^2``; one
        number is the weight of every module (a :class:`Scene` stores the
        array of its ``n`` modules).
    """

    rod_min: float = PAPER_ROD_MIN
    rod_max: float = PAPER_ROD_MAX
    weights: np.ndarray | float = PAPER_WEIGHT


@dataclass(frozen=True, eq=False)
class PlannerOptions(ValueObject):
    """Options of the default (physically valid) planner.

    Attributes
    ----------
    clearance : float
        Least distance required from any member's surface to any obstacle.
    member_radius : float
        Every member is a segment of this radius.
    self_clearance : float or None
        Least distance required between the surfaces of members of modules two
        or more apart (the arm against itself); None: the same as ``clearance``
        (:attr:`required_self_clearance`).
    start : array, shape (n, 3) or None
        Start actuator lengths; None means every actuator at mid-stroke.
    normal : array, shape (3,) or None
        Optional goal for the end-plate normal (unit vector, world frame).
    normal_tolerance_deg : float
        With ``normal``: hard goal, angle error at most this (degrees).
    normal_weight : float
        With ``normal`` and ``normal_weight > 0``: a weighted goal instead.
    objective : str
        ``"motion"`` (least actuator motion from the start) or ``"paper"``.
    """

    clearance: float = 0.0
    member_radius: float = 0.0
    start: np.ndarray | None = None
    normal: np.ndarray | None = None
    normal_tolerance_deg: float = 1.0
    normal_weight: float = 0.0
    objective: str = "motion"
    self_clearance: float | None = None

    @property
    def required_self_clearance(self) -> float:
        """``self_clearance``, or ``clearance`` where it is not given (length unit)."""
        return float(self.clearance if self.self_clearance is None else self.self_clearance)


@dataclass(frozen=True, eq=False)
class MotionLimits(ValueObject):
    """Per-actuator limits for motion over time (length unit per s, s^2, s^3)."""

    max_velocity: float = 20.0
    max_acceleration: float = 40.0
    max_jerk: float = 200.0


@dataclass(frozen=True, eq=False)
class Loads(ValueObject):
    """A load on the end plate and the actuators' limits under it (``[loads]``).

    The load acts on the end plate, about the tip ``O_n``, in the world frame
    (:func:`vgt.statics`, ``docs/loads.md``).

    Attributes
    ----------
    tip_force : array, shape (3,)
        Force on the end plate (force unit, e.g. N with mm).
    tip_moment : array, shape (3,)
        Moment on the end plate about the tip (force x length).
    actuator_force_max : float or None
        Largest ``|axial force|`` of every actuator (force unit); plans keep
        it. None: no limit.
    actuator_stiffness : float or None
        Axial stiffness of every actuator (force per length), for the tip's
        compliance and deflection. None: the actuators are not springs.
    """

    tip_force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tip_moment: np.ndarray = field(default_factory=lambda: np.zeros(3))
    actuator_force_max: float | None = None
    actuator_stiffness: float | None = None

    def __post_init__(self) -> None:
        for key in ("tip_force", "tip_moment"):
            object.__setattr__(self, key, _matrix(getattr(self, key), f"loads.{key}", (3,)))
        for key in ("actuator_force_max", "actuator_stiffness"):
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, _number(value, f"loads.{key}", positive=True))

    @property
    def wrench(self) -> np.ndarray:
        """``(tip_force, tip_moment)``, shape (6,)."""
        return np.concatenate([self.tip_force, self.tip_moment]).astype(float)


@dataclass(frozen=True)
class Scene:
    """A VGT arm of ``n_modules`` identical modules and its world.

    Attributes
    ----------
    module : ModuleGeometry
    n_modules : int
    paper : PaperModel
    planner : PlannerOptions
    motion : MotionLimits
    obstacles : tuple of Sphere, Capsule or Box
    loads : Loads or None
        The ``[loads]`` section; None when the scene has none.
    """

    module: ModuleGeometry
    n_modules: int
    paper: PaperModel = field(default_factory=PaperModel)
    planner: PlannerOptions = field(default_factory=PlannerOptions)
    motion: MotionLimits = field(default_factory=MotionLimits)
    obstacles: tuple[Obstacle, ...] = ()
    loads: Loads | None = None

    def __post_init__(self) -> None:
        n = self.n_modules
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise SceneError("chain.modules", n, "must be an integer >= 1")
        w = np.asarray(self.paper.weights, dtype=float)
        if w.ndim == 0:
            w = np.full(n, float(w))
        if w.shape != (n,):
            raise SceneError("paper.weights", w.tolist(), f"expected one number or a list of {n}")
        object.__setattr__(self, "paper", replace(self.paper, weights=w))
        if self.planner.start is not None and np.shape(self.planner.start) != (n, 3):
            raise SceneError(
                "planner.start",
                np.shape(self.planner.start),
                f"expected {n} rows of 3 actuator lengths",
            )
        object.__setattr__(self, "obstacles", tuple(self.obstacles))

    @property
    def start_actuators(self) -> np.ndarray:
        """Start actuator lengths (n, 3): ``planner.start`` or every actuator at mid-stroke."""
        if self.planner.start is not None:
            return np.array(self.planner.start, dtype=float)
        mid = 0.5 * (self.module.actuator_min + self.module.actuator_max)
        return np.full((self.n_modules, 3), mid)

    def to_dict(self) -> dict[str, Any]:
        """The scene as a dictionary shaped like the TOML file (see :func:`scene_to_dict`)."""
        return scene_to_dict(self)

    @property
    def spheres(self) -> list[Sphere]:
        """The spherical obstacles."""
        return [s for s in (ob.as_sphere() for ob in self.obstacles) if s is not None]


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The scene-file form of ``scene``: plain numbers and lists, every section present.

    ``scene_from_dict(scene_to_dict(scene)) == scene``. ``loads`` is present
    only when the scene has a ``[loads]`` section.
    """
    planner: dict[str, Any] = {}
    for f in fields(scene.planner):
        value = getattr(scene.planner, f.name)
        if value is not None:
            planner[f.name] = np.asarray(value).tolist() if f.name in ("start", "normal") else value
    out: dict[str, Any] = {
        "module": {key: float(getattr(scene.module, key)) for key in _MODULE_KEYS},
        "chain": {"modules": int(scene.n_modules)},
        "paper": {
            "rod_min": float(scene.paper.rod_min),
            "rod_max": float(scene.paper.rod_max),
            "weights": np.asarray(scene.paper.weights, dtype=float).tolist(),
        },
        "planner": planner,
        "motion": {f.name: float(getattr(scene.motion, f.name)) for f in fields(scene.motion)},
        "obstacles": [ob.to_dict() for ob in scene.obstacles],
    }
    if scene.loads is not None:
        loads = scene.loads
        out["loads"] = {
            "tip_force": np.asarray(loads.tip_force, dtype=float).tolist(),
            "tip_moment": np.asarray(loads.tip_moment, dtype=float).tolist(),
        }
        for key in ("actuator_force_max", "actuator_stiffness"):
            if getattr(loads, key) is not None:
                out["loads"][key] = float(getattr(loads, key))
    return out


def paper_stroke(
    batten: float, longeron: float, joint_offset: float, rod_min: float, rod_max: float
) -> tuple[float, float]:
    """Actuator stroke of a straight module whose rod length spans ``[rod_min, rod_max]``.

    Equal actuators ``L`` give a straight module; the longest rod needs the
    shortest actuators, so ``actuator_min`` maps to ``rod_max``.
    """
    from .module import inverse  # geometry only, no stroke needed

    probe = ModuleGeometry(batten, longeron, joint_offset, 1.0, 2.0)
    lo = inverse(probe, [rod_max, 0.0, 0.0])[0]
    hi = inverse(probe, [rod_min, 0.0, 0.0])[0]
    return float(lo), float(hi)


def paper_example() -> Scene:
    """The paper's 3-module arm (Tables 1-2): ``l0 = l = 475``, ``s = 82``, one sphere.

    The actuator stroke is the one that maps exactly to the rod limits
    740..850 of a straight module (about 493.0157..665.2070).
    """
    lo, hi = paper_stroke(PAPER_BATTEN, PAPER_LONGERON, PAPER_OFFSET, PAPER_ROD_MIN, PAPER_ROD_MAX)
    geom = ModuleGeometry(PAPER_BATTEN, PAPER_LONGERON, PAPER_OFFSET, lo, hi)
    return Scene(geom, 3, obstacles=(Sphere(np.array([400.0, 400.0, 400.0]), 300.0),))


# ----------------------------------------------------------------------------- reading

_SECTIONS = {"module", "chain", "paper", "planner", "motion", "obstacles", "loads"}
_MODULE_KEYS = ("batten", "longeron", "joint_offset", "actuator_min", "actuator_max")


def load_scene(path: str | Path) -> Scene:
    """Read and check a scene file (TOML).

    Raises
    ------
    SceneError
        For a missing file, invalid TOML, or an unknown, missing or bad key.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise SceneError("config", str(p), f"cannot read the file ({err.strerror})") from err
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError("config", str(p), f"invalid TOML: {err}") from err
    return scene_from_dict(data)


def scene_from_dict(data: Mapping[str, Any]) -> Scene:
    """Build a :class:`Scene` from a dictionary shaped like the TOML file."""
    _unknown(data, _SECTIONS, "")
    geom = _module(_section(data, "module", required=True))
    chain = _section(data, "chain", required=True)
    _unknown(chain, {"modules"}, "chain.")
    n = _require(chain, "modules", "chain.")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SceneError("chain.modules", n, "must be an integer >= 1")
    paper = _paper(_section(data, "paper"), n)
    planner = _planner(_section(data, "planner"), n)
    motion = _motion(_section(data, "motion"))
    obstacles = data.get("obstacles", [])
    if not isinstance(obstacles, list):
        raise SceneError("obstacles", obstacles, "expected an array of tables [[obstacles]]")
    obs = tuple(_obstacle(o, f"obstacles[{i}]") for i, o in enumerate(obstacles))
    loads = _loads(_section(data, "loads")) if "loads" in data else None
    return Scene(geom, n, paper, planner, motion, obs, loads)


def _section(data: Mapping[str, Any], name: str, required: bool = False) -> Mapping[str, Any]:
    if name not in data:
        if required:
            raise SceneError(name, None, f"the [{name}] section is required")
        return {}
    sec = data[name]
    if not isinstance(sec, Mapping):
        raise SceneError(name, sec, "expected a table")
    return sec


def _unknown(table: Mapping[str, Any], allowed: Iterable[str], prefix: str) -> None:
    for key in table:
        if key not in allowed:
            raise SceneError(
                f"{prefix}{key}", table[key], f"unknown key (allowed: {', '.join(sorted(allowed))})"
            )


def _require(table: Mapping[str, Any], key: str, prefix: str) -> Any:
    if key not in table:
        raise SceneError(f"{prefix}{key}", None, "missing required key")
    return table[key]


def _number(value: Any, key: str, *, positive: bool = False, nonneg: bool = False) -> float:
    low = 0.0 if positive or nonneg else -math.inf
    return check_real(value, key, low, strict=positive, finite=True, error=SceneError)


def _module(sec: Mapping[str, Any]) -> ModuleGeometry:
    _unknown(sec, set(_MODULE_KEYS), "module.")
    values = {key: _number(_require(sec, key, "module."), f"module.{key}") for key in _MODULE_KEYS}
    try:
        return ModuleGeometry(**values)
    except GeometryError as err:
        raise SceneError(f"module.{err.name}", err.value, err.reason) from err


def _paper(sec: Mapping[str, Any], n: int) -> PaperModel:
    _unknown(sec, {"rod_min", "rod_max", "weights"}, "paper.")
    rod_min = _number(sec.get("rod_min", PAPER_ROD_MIN), "paper.rod_min", positive=True)
    rod_max = _number(sec.get("rod_max", PAPER_ROD_MAX), "paper.rod_max", positive=True)
    if rod_min >= rod_max:
        raise SceneError("paper.rod_min", rod_min, f"must be below paper.rod_max = {rod_max:g}")
    w = sec.get("weights", PAPER_WEIGHT)
    if isinstance(w, list):
        if len(w) != n:
            raise SceneError("paper.weights", w, f"expected one number or a list of {n}")
        weights = np.array([_number(x, "paper.weights", nonneg=True) for x in w])
    else:
        weights = np.full(n, _number(w, "paper.weights", nonneg=True))
    return PaperModel(rod_min, rod_max, weights)


def _planner(sec: Mapping[str, Any], n: int) -> PlannerOptions:
    allowed = {
        "clearance",
        "member_radius",
        "self_clearance",
        "start",
        "normal",
        "normal_tolerance_deg",
        "normal_weight",
        "objective",
    }
    _unknown(sec, allowed, "planner.")
    opts: dict[str, Any] = {}
    for key in ("clearance", "member_radius", "self_clearance", "normal_weight"):
        if key in sec:
            opts[key] = _number(sec[key], f"planner.{key}", nonneg=True)
    if "normal_tolerance_deg" in sec:
        tol = _number(sec["normal_tolerance_deg"], "planner.normal_tolerance_deg", nonneg=True)
        if tol >= 180:
            raise SceneError("planner.normal_tolerance_deg", tol, "must be below 180")
        opts["normal_tolerance_deg"] = tol
    if "start" in sec:
        start = _matrix(sec["start"], "planner.start", (n, 3))
        if np.any(start <= 0):
            raise SceneError("planner.start", sec["start"], "actuator lengths must be > 0")
        opts["start"] = start
    if "normal" in sec:
        normal = _matrix(sec["normal"], "planner.normal", (3,))
        norm = np.linalg.norm(normal)
        if norm == 0:
            raise SceneError("planner.normal", sec["normal"], "must be a non-zero vector")
        opts["normal"] = normal / norm
    if "objective" in sec:
        if sec["objective"] not in ("motion", "paper"):
            raise SceneError("planner.objective", sec["objective"], 'expected "motion" or "paper"')
        opts["objective"] = sec["objective"]
    return PlannerOptions(**opts)


def _motion(sec: Mapping[str, Any]) -> MotionLimits:
    keys = ("max_velocity", "max_acceleration", "max_jerk")
    _unknown(sec, set(keys), "motion.")
    return MotionLimits(
        **{k: _number(sec[k], f"motion.{k}", positive=True) for k in keys if k in sec}
    )


def _loads(sec: Mapping[str, Any]) -> Loads:
    keys = ("tip_force", "tip_moment", "actuator_force_max", "actuator_stiffness")
    _unknown(sec, set(keys), "loads.")
    return Loads(**{k: sec[k] for k in keys if k in sec})  # each value checked by Loads


def _matrix(value: Any, key: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise SceneError(key, value, "expected numbers") from err
    if arr.shape != shape:
        raise SceneError(key, value, f"expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SceneError(key, value, "every value must be finite")
    return arr


def _obstacle(table: Mapping[str, Any], prefix: str) -> Obstacle:
    """One ``[[obstacles]]`` table: numbers checked here, the shape by its own class."""
    if not isinstance(table, Mapping):
        raise SceneError(prefix, table, "expected a table")
    values = {
        key: value if key == "type" else _numbers(value, f"{prefix}.{key}")
        for key, value in table.items()
    }
    try:
        return obstacle_from_dict(values)
    except InputError as err:
        if isinstance(err, SceneError):
            raise
        raise SceneError(f"{prefix}.{err.name}", err.value, err.reason) from err


def _numbers(value: Any, key: str) -> float | np.ndarray:
    """A finite number, or an array of finite numbers, from a scene value."""
    if isinstance(value, list):
        try:
            shape = np.shape(value)
        except ValueError as err:  # ragged nested lists
            raise SceneError(key, value, "expected numbers in rows of equal length") from err
        return _matrix(value, key, shape)
    return _number(value, key)
