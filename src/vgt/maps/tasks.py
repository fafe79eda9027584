"""One task of a map: plan a contiguous range of targets, return its table.

This is the function the Dask workers run. It takes the scene (scattered
once to every worker), the :class:`~vgt.maps.targets.TargetSet` and an
index range, so a task ships a few numbers, not coordinates.

Columns of a batch (one row per target): ``target_index, x, y, z, status,
proof, success, reached, tip_error, min_clearance, min_self_clearance, stroke_margin,
tip_x, tip_y, tip_z, solve_time`` and the actuator lengths ``l<module>_<k>``
(NaN where the plan has none; ``min_self_clearance`` is NaN for the paper's
method, whose rod model has no members; ``proof`` names the proof that refused
the target, ``vgt.planning.physical.structured.PROOFS``, empty where none
did). A scene with ``[loads]`` adds ``force_margin`` (``actuator_force_max -
max |f|`` of the planned configuration, NaN without a limit) and ``deflection``
(the tip's displacement ``|C w|`` under the load, length unit, NaN without
``actuator_stiffness``) after ``stroke_margin`` (:func:`load_columns`).
With ``reuse`` (:func:`plan_range`) a ``start`` column follows ``proof``
(:data:`START_LABELS`). ``success`` is the planner's verdict, exactly what
:func:`vgt.plan` says for that target (with ``reuse``: what it says when the
warm start of the row's ``start`` is its first start, see :func:`plan_range`);
``reached`` is ``success`` and the tip within ``tip_tol`` of the target (the
paper's rod model trades reach for short rods, so its successful plans may
stop short of the target).
"""

from __future__ import annotations

import time
from typing import Any, cast

import numpy as np

from ..scene import Scene
from .forward import ForwardMap
from .targets import TargetSet

__all__ = [
    "LOAD_COLUMNS",
    "METHODS",
    "REUSE_RADIUS",
    "START_LABELS",
    "column_names",
    "encode_part",
    "load_columns",
    "plan_part",
    "plan_range",
]

METHODS = ("default", "paper")


#: The batch table's columns before the actuators'.
BASE_COLUMNS = (
        "target_index",
        "x",
        "y",
        "z",
        "status",
        "proof",
        "success",
        "reached",
        "tip_error",
        "min_clearance",
        "min_self_clearance",
        "stroke_margin",
        "tip_x",
        "tip_y",
        "tip_z",
        "solve_time",
)  # fmt: skip


#: The columns a scene with ``[loads]`` adds after ``stroke_margin``.
LOAD_COLUMNS = ("force_margin", "deflection")

#: Values of the ``start`` column of a map with ``reuse``: the row is the plan started
#: from a forward-map witness (``"forward"``) or from an earlier reached target of the
#: same task (``"neighbour"``), after the single plan refused it; ``"single"``: that warm
#: plan did not succeed either and the row is the single :func:`vgt.plan`'s refusal;
#: ``""``: no warm start was tried (the single plan succeeded, a proof refused, or no
#: witness was near), the row is the single plan's.
START_LABELS = ("forward", "neighbour", "single", "")

#: A warm start is tried only from a witness whose tip is at most this many battens
#: from the target (farther, the row is the single plan's).
REUSE_RADIUS = 0.5


def column_names(n_modules: int, loads: bool = False, reuse: bool = False) -> list[str]:
    """Every column of a batch table, in order.

    ``loads``: with :data:`LOAD_COLUMNS`; ``reuse``: with ``start`` after ``proof``.
    """
    base = list(BASE_COLUMNS)
    if reuse:
        base.insert(base.index("proof") + 1, "start")
    if loads:
        at = base.index("stroke_margin") + 1
        base[at:at] = LOAD_COLUMNS
    return [*base, *(f"l{i + 1}_{k + 1}" for i in range(n_modules) for k in range(3))]


def load_columns(scene: Scene, actuators: np.ndarray) -> dict[str, np.ndarray]:
    """``force_margin`` and ``deflection`` of planned configurations (k, n, 3), each (k,).

    NaN for a target without a configuration, without a force limit (the
    margin) or without ``actuator_stiffness`` (the deflection).
    """
    from ..errors import AssemblyError
    from ..loads import load_response

    k = len(actuators)
    out = {"force_margin": np.full(k, np.nan), "deflection": np.full(k, np.nan)}
    loads = scene.loads
    if loads is None:
        return out
    rows = np.flatnonzero(np.isfinite(actuators).all(axis=(1, 2)))
    try:
        parts = [(rows, *load_response(scene, actuators[rows]))] if rows.size else []
    except AssemblyError:  # one that cannot be assembled: the others one at a time
        parts = []
        for j in rows:
            try:
                parts.append((np.array([j]), *load_response(scene, actuators[j : j + 1])))
            except AssemblyError:
                pass
    for idx, forces, deflection in parts:
        if loads.actuator_force_max is not None:
            out["force_margin"][idx] = loads.actuator_force_max - np.abs(forces).max(axis=(1, 2))
        if deflection is not None:
            out["deflection"][idx] = np.linalg.norm(deflection[:, :3], axis=1)
    return out


def _paper_batch(scene: Scene, targets: np.ndarray, options: dict[str, Any]):
    """The one call of the paper's vectorised batch solver."""
    from ..planning import plan_paper_batch

    return plan_paper_batch(scene, targets, **options)


def _plan_paper(scene: Scene, targets: np.ndarray, options: dict[str, Any]) -> dict[str, Any]:
    """Problem (17) for every target, then the checks :func:`vgt.plan` applies to one plan."""
    from ..planning import FEASIBILITY_TOL
    from ..planning.api import actuator_verdicts

    res = _paper_batch(scene, targets, options)
    act, margin, verdict = actuator_verdicts(scene, res.nodes)
    status = res.status.astype(object)
    conv = status == "converged"
    status[conv & ~(res.max_violation <= FEASIBILITY_TOL)] = "infeasible"
    conv = status == "converged"
    status[conv & (verdict != "ok")] = verdict[conv & (verdict != "ok")]
    k = len(targets)
    return {
        "status": status.astype(str),
        "tip": res.tip,
        "actuators": act,
        "min_clearance": _node_clearance(scene, res.nodes),
        "min_self_clearance": np.full(k, np.nan),  # the rod model has no members
        "proof": np.full(k, ""),
        "stroke_margin": margin,
        "solve_time": np.full(k, res.solve_time / max(k, 1)),
    }


def _node_clearance(scene: Scene, nodes: np.ndarray) -> np.ndarray:
    """Smallest distance of a node to a sphere's surface (the paper's model keeps nodes out)."""
    if not scene.spheres:
        return np.full(len(nodes), np.inf)
    d = [np.linalg.norm(nodes - s.center, axis=-1).min(axis=-1) - s.radius for s in scene.spheres]
    return np.min(d, axis=0)


class _Witnesses:
    """Configurations with a known clear tip: the forward map's, then the task's reached rows."""

    def __init__(self, forward: ForwardMap, n: int) -> None:
        self.tips = [np.asarray(forward.tips, dtype=float).reshape(-1, 3)]
        self.actuators = [np.asarray(forward.actuators, dtype=float).reshape(-1, n, 3)]
        self.kinds = [np.zeros(len(self.tips[0]), dtype=bool)]  # False: forward, True: neighbour
        self._cat: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def add(self, tip: np.ndarray, actuators: np.ndarray) -> None:
        """A reached target's tip (3,) and configuration (n, 3)."""
        self.tips.append(np.asarray(tip, dtype=float).reshape(1, 3))
        self.actuators.append(np.asarray(actuators, dtype=float)[None])
        self.kinds.append(np.ones(1, dtype=bool))
        self._cat = None

    def nearest(self, target: np.ndarray, radius: float) -> tuple[np.ndarray, str] | None:
        """The configuration whose tip is nearest ``target`` and its label, if within ``radius``."""
        if self._cat is None:
            self._cat = (
                np.concatenate(self.tips),
                np.concatenate(self.actuators),
                np.concatenate(self.kinds),
            )
        tips, acts, kinds = self._cat
        if not len(tips):
            return None
        d = np.einsum("ij,ij->i", tips - target, tips - target)
        j = int(np.argmin(d))
        if not d[j] <= radius * radius:
            return None
        return acts[j], ("neighbour" if kinds[j] else "forward")


def _warm(options: dict[str, Any], start: np.ndarray) -> dict[str, Any]:
    """The options of a warm plan: ``start`` the witness; the structured search alone.

    The single plan it follows already ran the SLSQP planner where its search
    hands over (option ``reference``); the warm plan adds the start only, so it
    does not run SLSQP again unless ``options`` ask for ``reference`` or SLSQP.
    """
    out = {**options, "start": start}
    if out.get("solver", "structured") in ("structured", "auto") and "reference" not in out:
        out["reference"] = False
    return out


def _plan_default(
    scene: Scene,
    targets: np.ndarray,
    options: dict[str, Any],
    reuse: ForwardMap | None = None,
) -> dict[str, Any]:
    """The default planner, target after target (each a nonlinear program).

    Without ``reuse`` each row is what :func:`vgt.plan` returns for that
    target and ``options``. With it, a target that the single plan refuses
    without a proof and that has a witness within :data:`REUSE_RADIUS`
    battens (the forward map's, or a target reached earlier in this call) is
    planned again with that configuration as the ``start``: that plan is the
    row if it succeeds, the single plan otherwise. ``solve_time`` is both plans'.
    """
    from ..planning.api import plan
    from ..planning.physical.result import PhysicalPlanResult

    k, n = len(targets), scene.n_modules
    pool = None if reuse is None else _Witnesses(reuse, n)
    radius = REUSE_RADIUS * scene.module.batten
    out = {
        "status": np.empty(k, dtype=object),
        "tip": np.full((k, 3), np.nan),
        "actuators": np.full((k, n, 3), np.nan),
        "min_clearance": np.full(k, np.nan),
        "min_self_clearance": np.full(k, np.nan),
        "stroke_margin": np.full(k, np.nan),
        "solve_time": np.zeros(k),
        "proof": np.full(k, "", dtype=object),
        "start": np.full(k, "", dtype=object),
    }
    for j, t in enumerate(targets):
        r = cast(PhysicalPlanResult, plan(scene, t, "default", **options))
        spent = r.solve_time
        # a search's refusal is "not a proof": a start near a clear witness may still reach
        got = None
        if pool is not None and not r.success and not r.diagnostics.get("proof"):
            got = pool.nearest(t, radius)
        if got is not None:
            warm = cast(PhysicalPlanResult, plan(scene, t, "default", **_warm(options, got[0])))
            spent += warm.solve_time
            out["start"][j] = "single"
            if warm.success:
                r, out["start"][j] = warm, got[1]
        if pool is not None and r.success and r.actuators is not None:
            pool.add(r.tip, r.actuators)
        out["status"][j] = r.status
        out["tip"][j] = r.tip
        if r.actuators is not None:
            out["actuators"][j] = r.actuators
        out["min_clearance"][j] = r.min_clearance
        out["min_self_clearance"][j] = r.min_self_clearance
        out["stroke_margin"][j] = r.stroke_margin
        out["solve_time"][j] = spent
        out["proof"][j] = r.diagnostics.get("proof", "")
    out["status"] = out["status"].astype(str)
    out["proof"] = out["proof"].astype(str)
    out["start"] = out["start"].astype(str)
    return out


def plan_range(
    scene: Scene,
    targets: TargetSet,
    start: int,
    stop: int,
    method: str,
    options: dict[str, Any],
    tip_tol: float,
    reuse: ForwardMap | None = None,
) -> tuple[dict[str, np.ndarray], float]:
    """Plan targets ``start .. stop - 1`` of ``targets``.

    Parameters
    ----------
    scene : Scene
    targets : TargetSet
    start, stop : int
        The index range.
    method : {"default", "paper"}
    options : dict
        Planner options (as for :func:`vgt.plan`, or the paper's batch solver).
    tip_tol : float
        Largest tip error of a reached target (length unit).
    reuse : ForwardMap, optional
        Warm starts (method "default" only). Each target is planned by
        :func:`vgt.plan` as without it; a target that plan does not reach,
        refused without a proof, and with a witness within
        :data:`REUSE_RADIUS` battens (from this forward map, or a target
        reached earlier in this range, in index order) is planned once more
        with that witness as ``start`` (which is also the centre of the
        plan's least-motion objective; without the SLSQP fallback, which the
        single plan ran, unless ``options`` set ``reference`` or
        ``solver="slsqp"``). That plan is the row if it succeeds;
        otherwise the single plan is. So a row never fails where the single
        plan succeeds (a single plan's success is the row itself), every
        success passed the check from scratch, and a row may succeed where
        the single plan, a bounded local search, says ``"unreachable"``.
        Which rows reach beyond the single plan can depend on how the
        targets are cut into ranges. The ``start`` column says which start
        answered (:data:`START_LABELS`).

    Returns
    -------
    columns : dict of str to ndarray, each shape (stop - start,)
        The batch table (:func:`column_names`).
    seconds : float
        Wall-clock time of the planning in this task.
    """
    t0 = time.perf_counter()
    pts = targets.coords(start, stop)
    if method == "paper":
        res = _plan_paper(scene, pts, options)
    else:
        res = _plan_default(scene, pts, options, reuse)
    success = res["status"] == "converged"
    tip_error = np.linalg.norm(res["tip"] - pts, axis=1)
    cols: dict[str, np.ndarray] = {
        "target_index": np.arange(start, stop, dtype=np.int64),
        "x": pts[:, 0],
        "y": pts[:, 1],
        "z": pts[:, 2],
        "status": res["status"],
        "proof": np.asarray(res["proof"], dtype=str),
        **({} if reuse is None else {"start": np.asarray(res["start"], dtype=str)}),
        "success": success,
        "reached": success & (tip_error <= tip_tol),
        "tip_error": tip_error,
        "min_clearance": np.asarray(res["min_clearance"], dtype=float),
        "min_self_clearance": np.asarray(res["min_self_clearance"], dtype=float),
        "stroke_margin": np.asarray(res["stroke_margin"], dtype=float),
        **({} if scene.loads is None else load_columns(scene, res["actuators"])),
        "tip_x": res["tip"][:, 0],
        "tip_y": res["tip"][:, 1],
        "tip_z": res["tip"][:, 2],
        "solve_time": res["solve_time"],
    }
    act = res["actuators"].reshape(len(pts), -1)
    names = column_names(scene.n_modules, scene.loads is not None, reuse is not None)
    for c, name in enumerate(names[-3 * scene.n_modules :]):
        cols[name] = act[:, c]
    return cols, time.perf_counter() - t0


def encode_part(columns: dict[str, np.ndarray]) -> bytes:
    """The batch table as Parquet bytes; ``status`` dictionary-encoded with every status.

    Encoding happens on the worker, so the client only writes bytes to disk.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..planning import STATUS_MESSAGES

    names = sorted(STATUS_MESSAGES)
    codes = np.searchsorted(names, columns["status"]).astype(np.int8)
    cols = dict(columns)
    cols["status"] = pa.DictionaryArray.from_arrays(pa.array(codes), pa.array(names))
    sink = pa.BufferOutputStream()
    # dictionary-encoding the float columns (pyarrow's default) costs 5x the time, for nothing
    pq.write_table(pa.table(cols), sink, use_dictionary=["status"])
    return sink.getvalue().to_pybytes()


def plan_part(
    scene: Scene,
    targets: TargetSet,
    start: int,
    stop: int,
    method: str,
    options: dict[str, Any],
    tip_tol: float,
    reuse: ForwardMap | None = None,
) -> tuple[bytes, float, float]:
    """:func:`plan_range` as Parquet bytes (:func:`encode_part`), planning and encoding time (s)."""
    cols, seconds = plan_range(scene, targets, start, stop, method, options, tip_tol, reuse)
    t0 = time.perf_counter()
    data = encode_part(cols)
    return data, seconds, time.perf_counter() - t0
