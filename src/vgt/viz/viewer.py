"""A self-contained 3D viewer in one HTML file: the truss, obstacles, paths, maps, playback.

The page is drawn by three.js (vendored in ``vgt/viz/vendor``, see its
``README.md``) with depth, lighting and orbit/pan/zoom controls. The library,
the viewer script (``viewer.js``) and the data (JSON) are all inline, so the
file makes no network request and works offline.

What it shows:

- a **plan**: one configuration (and its target);
- a **move**: a :class:`vgt.motion.Motion` played in time, with its tip path
  and clearance;
- a **track**: any object with ``t`` and ``actuators`` (and optionally
  ``path``, the polyline the tip should follow, ``tip`` and ``clearance``),
  played like a move with the path drawn dashed;
- a **workspace map**: target points coloured by their planning status.

Members are shaded cylinders coloured by kind (battens, longerons, actuators,
offset links), obstacles shaded translucent solids.
"""

from __future__ import annotations

import base64
import html
import json
import re
from importlib import resources
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..chain import chain_fk
from ..errors import InputError
from ..scene import Scene
from ..truss import MEMBER_KINDS, MemberTable, member_table, world_joints

__all__ = [
    "KIND_COLORS",
    "STATUS_COLORS",
    "THREE_VERSION",
    "Playable",
    "viewer_data",
    "viewer_html",
    "write_viewer_html",
]

THREE_VERSION = "0.187.0"
"""The vendored three.js release (``vgt/viz/vendor/three.min.js``)."""

KIND_COLORS = {
    "batten": "#1f5fa8",
    "longeron": "#8a9499",
    "actuator": "#e67e22",
    "offset": "#2e9e4f",
}
"""Colour of each member kind in the viewer and the snapshots."""

STATUS_COLORS = {
    "converged": "#27ae60",
    "success": "#27ae60",
    "unreachable": "#95a5a6",
    "infeasible": "#c0392b",
    "stroke_violation": "#d35400",
    "iteration_limit": "#f1c40f",
    "qp_failure": "#8e44ad",
    "failure": "#c0392b",
}
"""Colour of a planning status in workspace maps (other statuses get a fallback palette)."""

_FALLBACK = ("#2980b9", "#16a085", "#7f8c8d", "#e84393", "#6d214f", "#b33939")


class Playable(Protocol):
    """Anything the viewer can play: sample times and the actuator lengths at them.

    Attributes
    ----------
    t : array, shape (k,)
        Sample times (s), increasing.
    actuators : array, shape (k, n, 3)
        Actuator lengths at the samples (length unit).

    A :class:`vgt.motion.Motion` is one; so is a tracking result. Optional
    attributes the viewer uses when present: ``clearance`` (k,), ``tip`` (k, 3)
    or ``nodes`` (k, n, 3) for the tip path, and ``path`` (p, 3) or (p, 6), the
    polyline the tip should follow. Read-only attributes are enough (frozen
    dataclasses such as :class:`vgt.motion.Motion` and the tracking result).
    """

    @property
    def t(self) -> Any:
        """Sample times (s), shape (k,)."""

    @property
    def actuators(self) -> Any:
        """Actuator lengths, shape (k, n, 3)."""


_DRAWN_KINDS = ("sphere", "capsule", "box")


def _obstacle_tables(scene: Scene) -> list[dict[str, Any]]:
    """Every obstacle in its scene-file form (``Obstacle.to_dict``), checked drawable."""
    for ob in scene.obstacles:
        if ob.kind not in _DRAWN_KINDS:
            raise InputError("obstacle", ob, f"the viewer draws {', '.join(_DRAWN_KINDS)}")
    return [ob.to_dict() for ob in scene.obstacles]


def _b64(a: ArrayLike, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def _playable(scene: Scene, motion: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Times (k,) and actuators (k, n, 3) of a motion, a track or one configuration."""
    if motion is None:
        motion = scene.start_actuators
    n = scene.n_modules
    if hasattr(motion, "t") and hasattr(motion, "actuators"):
        t = np.asarray(motion.t, dtype=float).reshape(-1)
        act = np.asarray(motion.actuators, dtype=float)
        if act.shape != (t.size, n, 3):
            raise InputError(
                "motion.actuators",
                f"shape {act.shape}",
                f"expected shape ({t.size}, {n}, 3), one row per sample time",
            )
        if t.size == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
            raise InputError("motion.t", t[:5], "sample times must be finite and non-decreasing")
        return t, act
    act = np.asarray(motion, dtype=float)
    if act.size != n * 3:
        raise InputError(
            "motion", f"shape {act.shape}", f"a configuration needs {n} x 3 actuator lengths"
        )
    return np.zeros(1), act.reshape(1, n, 3)


def _tip_trace(scene: Scene, motion: Any, act: NDArray[np.float64]) -> NDArray[np.float64]:
    """The full-rate tip path (k, 3) of a motion; empty for one configuration."""
    if len(act) < 2:
        return np.empty((0, 3))
    if getattr(motion, "tip", None) is not None:
        return np.asarray(motion.tip, dtype=float).reshape(-1, 3)
    if getattr(motion, "nodes", None) is not None:
        return np.asarray(motion.nodes, dtype=float)[:, -1, :]
    return np.asarray(chain_fk(scene.module, act).tip)


def _clearances(
    scene: Scene, motion: Any, idx: NDArray[np.intp], act: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Clearance at the shown frames (F,), from the motion when it has it."""
    given = getattr(motion, "clearance", None)
    if given is not None and np.size(given) == len(act):
        return np.asarray(given, dtype=float)[idx]
    from ..motion.clearance import clearance

    return np.atleast_1d(clearance(scene, act[idx]))


def _truss_points(
    scene: Scene, act: NDArray[np.float64]
) -> tuple[NDArray[np.float64], MemberTable]:
    """Every truss joint per frame (F, 9n + 3, 3) and the member table (ends index them)."""
    points, _ = world_joints(scene.module, chain_fk(scene.module, act))
    return np.asarray(points, dtype=float), member_table(
        scene.n_modules, scene.module.joint_offset > 0
    )


def _status_block(points: ArrayLike, statuses: ArrayLike) -> dict[str, Any]:
    """The workspace-map part of the data: points, status index per point, colours, counts."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError("points", f"shape {pts.shape}", "workspace points need shape (N, 3)")
    st = np.asarray(statuses)
    if st.shape != (len(pts),):
        raise InputError(
            "statuses", f"shape {st.shape}", f"one status per point needs shape ({len(pts)},)"
        )
    if st.dtype == bool:
        st = np.where(st, "success", "failure")
    names, index, counts = np.unique(st.astype(str), return_inverse=True, return_counts=True)
    if len(names) > 255:
        raise InputError("statuses", len(names), "at most 255 distinct statuses can be drawn")
    fallback = iter(_FALLBACK * (1 + len(names) // len(_FALLBACK)))
    colors = [STATUS_COLORS.get(s) or next(fallback) for s in names]
    from scipy.spatial import cKDTree

    spacing = 0.0
    if len(pts) > 1:  # median distance to the nearest other point
        spacing = float(np.median(cKDTree(pts).query(pts, k=2)[0][:, 1]))
    return {
        "n": len(pts),
        "points_b64": _b64(pts, "<f4"),
        "status_b64": _b64(index, "u1"),
        "status_names": names.tolist(),
        "status_colors": colors,
        "counts": counts.tolist(),
        "dot_radius": 0.2 * spacing,
    }


def _reference_path(path: ArrayLike) -> NDArray[np.float64]:
    """The polyline (p, 3) of a path given as (p, 3) or (p, 6) (with normals)."""
    arr = np.asarray(path, dtype=float)
    if arr.ndim != 2 or arr.shape[1] not in (3, 6) or len(arr) < 2:
        raise InputError(
            "path", f"shape {arr.shape}", "a path needs shape (p, 3) or (p, 6), p >= 2"
        )
    if not np.all(np.isfinite(arr)):
        raise InputError("path", "non-finite values", "path vertices must be finite")
    return arr[:, :3]


def _mode(workspace: bool, track: bool, samples: int) -> str:
    if workspace:
        return "workspace"
    if track:
        return "track"
    return "move" if samples > 1 else "plan"


def viewer_data(
    scene: Scene,
    motion: Playable | ArrayLike | None = None,
    target: ArrayLike | None = None,
    *,
    max_frames: int = 600,
    path: ArrayLike | None = None,
    points: ArrayLike | None = None,
    statuses: ArrayLike | None = None,
) -> dict[str, Any]:
    """The data block of the viewer (JSON-ready).

    Parameters
    ----------
    scene : Scene
        Arm and obstacles.
    motion : Playable or array of shape (n, 3), optional
        A sampled motion or track (see :class:`Playable`), or one configuration;
        default the scene's start.
    target : array_like, shape (3,), optional
        Tip target to mark (world frame, length unit).
    max_frames : int
        The motion is decimated to at most this many frames (the tip path keeps
        every sample).
    path : array_like, shape (p, 3) or (p, 6), optional
        A polyline the tip should follow, drawn dashed; default ``motion.path``
        when the motion has one (the first three columns are used).
    points : array_like, shape (N, 3), optional
        Workspace-map targets, drawn as dots coloured by ``statuses``.
    statuses : sequence of str or bool, shape (N,), optional
        The planning status of each point (``True`` / ``False`` read as
        ``"success"`` / ``"failure"``).

    Returns
    -------
    dict
        Keys include ``mode`` (``"plan"``, ``"move"``, ``"track"`` or
        ``"workspace"``), ``times`` (F,), ``n_points`` (p), ``points_b64``
        (little-endian float32, F x p x 3, base64), ``edges`` (m x 2 point
        indices), ``kinds`` (m), ``clearance`` (F, ``None`` where infinite),
        ``tip`` (F x 3), ``tip_path`` (k x 3), ``obstacles``, ``workspace``.
    """
    if int(max_frames) < 2:
        raise InputError("max_frames", max_frames, "must be at least 2")
    if (points is None) != (statuses is None):
        raise InputError(
            "points" if statuses is None else "statuses",
            None,
            "a workspace map needs both points and statuses",
        )
    t, act = _playable(scene, motion)
    tip_trace = _tip_trace(scene, motion, act)
    idx = np.arange(t.size)
    if t.size > max_frames:
        idx = np.unique(np.linspace(0, t.size - 1, int(max_frames)).round().astype(int))
    clear = _clearances(scene, motion, idx, act)
    pts, table = _truss_points(scene, act[idx])
    if path is None:
        path = getattr(motion, "path", None)
    ref = None if path is None else _reference_path(path)
    work = None
    if points is not None and statuses is not None:
        work = _status_block(points, statuses)

    extent = [pts.reshape(-1, 3), tip_trace]
    extent += [ob.bounds() for ob in scene.obstacles]
    if target is not None:
        extent.append(np.asarray(target, dtype=float).reshape(1, 3))
    if ref is not None:
        extent.append(ref)
    if points is not None and len(np.asarray(points)):
        extent.append(np.asarray(points, dtype=float))
    allp = np.vstack(extent)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    scale = float(max(np.max(hi - lo), 1e-9))
    kinds = list(MEMBER_KINDS)
    mode = _mode(work is not None, ref is not None, t.size)
    radius = float(scene.planner.member_radius)
    return {
        "mode": mode,
        "kind_names": kinds,
        "kind_colors": [KIND_COLORS[k] for k in kinds],
        "actuator_kind": kinds.index("actuator"),
        "kinds": [kinds.index(k) for k in table.kind],
        "labels": list(table.label),
        "edges": np.asarray(table.ends).tolist(),
        "n_points": int(pts.shape[1]),
        "points_b64": _b64(pts, "<f4"),
        "times": np.round(t[idx], 6).tolist(),
        "tip": np.round(_frame_tips(scene, act[idx]), 3).tolist(),
        "clearance": [float(c) if np.isfinite(c) else None for c in clear],
        "required_clearance": float(scene.planner.clearance),
        "tip_path": np.round(tip_trace, 3).tolist(),
        "reference_path": None if ref is None else np.round(ref, 3).tolist(),
        "obstacles": _obstacle_tables(scene),
        "target": None if target is None else np.asarray(target, dtype=float).tolist(),
        "workspace": work,
        # drawn radius: the scene's member radius, else thin against the module and the view
        "member_radius": radius if radius > 0 else min(0.0045 * scale, 0.022 * scene.module.batten),
        "center": (0.5 * (lo + hi)).tolist(),
        "floor": float(lo[2]),
        "scale": scale,
        "autoplay": t.size > 1,
    }


def _frame_tips(scene: Scene, act: NDArray[np.float64]) -> NDArray[np.float64]:
    """Tip positions (F, 3) of the frames' configurations."""
    return np.asarray(chain_fk(scene.module, act).tip, dtype=float)


_PLACEHOLDER = re.compile(r"__VGT_[A-Z_]+?__")


def viewer_html(
    scene: Scene,
    motion: Playable | ArrayLike | None = None,
    target: ArrayLike | None = None,
    *,
    title: str = "vgt viewer",
    **options: Any,
) -> str:
    """The viewer as one HTML string; see :func:`write_viewer_html`."""
    from .._version import __version__

    pkg = resources.files("vgt.viz")
    data = json.dumps(viewer_data(scene, motion, target, **options), separators=(",", ":"))
    fills = {
        "__VGT_TITLE__": html.escape(title),
        "__VGT_VERSION__": __version__,
        "__VGT_THREE_VERSION__": THREE_VERSION,
        "__VGT_THREE__": (pkg / "vendor" / "three.min.js").read_text(encoding="utf-8"),
        "__VGT_SCRIPT__": (pkg / "viewer.js").read_text(encoding="utf-8"),
        # "<" only occurs inside JSON strings: escaped, it can never end the script element
        "__VGT_DATA__": data.replace("<", "\\u003c"),
    }
    template = (pkg / "viewer.html").read_text(encoding="utf-8")
    # one pass over the template: inserted text is never scanned for placeholders
    return _PLACEHOLDER.sub(lambda m: fills[m.group(0)], template)


def write_viewer_html(
    path: str | Path,
    scene: Scene,
    motion: Playable | ArrayLike | None = None,
    target: ArrayLike | None = None,
    *,
    title: str = "vgt viewer",
    **options: Any,
) -> Path:
    """Write the self-contained viewer (three.js, script and data inline; no network request).

    Parameters
    ----------
    path : str or Path
        Output ``.html`` file.
    scene : Scene
        Arm and obstacles.
    motion : Playable or array of shape (n, 3), optional
        The sampled motion or track to play (:class:`vgt.motion.Motion`, a
        tracking result, anything with ``t`` and ``actuators``), or one
        configuration to show; default the scene's start configuration.
    target : array_like, shape (3,), optional
        Tip target (world frame, length unit), drawn as a cross.
    title : str
        Page title.
    **options
        Passed to :func:`viewer_data`: ``max_frames`` (default 600), ``path``
        (a polyline for the tip, shape (p, 3)), ``points`` and ``statuses``
        (a workspace map, shapes (N, 3) and (N,)).

    Returns
    -------
    Path
        The file written.

    Examples
    --------
    >>> import vgt
    >>> from vgt.viz import write_viewer_html
    >>> scene = vgt.paper_example()
    >>> write_viewer_html("plan.html", scene, scene.start_actuators)  # doctest: +SKIP
    """
    out = Path(path)
    out.write_text(viewer_html(scene, motion, target, title=title, **options), encoding="utf-8")
    return out
