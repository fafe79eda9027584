"""A self-contained HTML viewer: every truss member, obstacles, target, tip path, playback.

The file holds its data (JSON) and a small hand-written canvas renderer
(``viewer.js``) inline; it makes no network request and works offline. Drag
to orbit, wheel to zoom, double-click to reset the view; play/pause and a time
slider drive the motion.
"""

from __future__ import annotations

import html
import json
from importlib import resources
from pathlib import Path

import numpy as np

from ..chain import chain_fk
from ..obstacles import Box, Capsule, Sphere
from ..scene import Scene
from ..truss import MEMBER_KINDS, truss_members

__all__ = ["KIND_COLORS", "viewer_data", "viewer_html", "write_viewer_html"]

KIND_COLORS = {
    "batten": "#1f5fa8",
    "longeron": "#7f8c8d",
    "actuator": "#e67e22",
    "offset": "#2e9e4f",
}
"""Colour of each member kind in the viewer and the snapshots."""


def _obstacle_dict(ob) -> dict:
    if isinstance(ob, Sphere):
        return {"type": "sphere", "center": ob.center.tolist(), "radius": ob.radius}
    if isinstance(ob, Capsule):
        return {"type": "capsule", "a": ob.a.tolist(), "b": ob.b.tolist(), "radius": ob.radius}
    if isinstance(ob, Box):
        return {
            "type": "box",
            "center": ob.center.tolist(),
            "half_extents": ob.half_extents.tolist(),
            "rotation": np.asarray(ob.rotation).tolist(),
        }
    raise TypeError(f"unknown obstacle {ob!r}")


def _frames(scene: Scene, motion, max_frames: int):
    """Times (F,), actuators (F, n, 3), full-rate tip path (k, 3), clearance (F,)."""
    if motion is None:
        motion = scene.start_actuators
    if hasattr(motion, "actuators") and hasattr(motion, "t"):
        t = np.asarray(motion.t, dtype=float)
        act = np.asarray(motion.actuators, dtype=float)
        clear = np.asarray(motion.clearance, dtype=float)
        tip_path = np.asarray(motion.nodes)[:, -1, :]
        if t.size > max_frames:
            idx = np.unique(np.linspace(0, t.size - 1, max_frames).round().astype(int))
            t, act, clear = t[idx], act[idx], clear[idx]
        return t, act, tip_path, clear
    act = np.asarray(motion, dtype=float).reshape(1, scene.n_modules, 3)
    from ..motion.clearance import clearance

    return np.zeros(1), act, np.empty((0, 3)), np.atleast_1d(clearance(scene, act))


def viewer_data(scene: Scene, motion=None, target=None, *, max_frames: int = 600) -> dict:
    """The data block of the viewer (JSON-ready).

    Parameters
    ----------
    scene : Scene
    motion : Motion or array of shape (n, 3), optional
        A sampled motion, or one configuration; default the scene's start.
    target : array_like, shape (3,), optional
        Tip target to mark.
    max_frames : int
        The motion is decimated to at most this many frames (the tip path keeps
        every sample).

    Returns
    -------
    dict
    """
    t, act, tip_path, clear = _frames(scene, motion, max_frames)
    pose = chain_fk(scene.module, act)
    mem = truss_members(scene.module, pose=pose)
    segs = np.round(mem.segments.reshape(len(t), -1, 6), 3)
    pts = [segs.reshape(-1, 3)]
    if tip_path.size:
        pts.append(tip_path)
    for ob in scene.obstacles:
        if isinstance(ob, Sphere):
            pts.append(ob.center + ob.radius * np.vstack([np.eye(3), -np.eye(3)]))
        elif isinstance(ob, Capsule):
            pts.append(np.vstack([ob.a, ob.b]))
        else:
            pts.append(ob.center[None])
    if target is not None:
        pts.append(np.asarray(target, dtype=float).reshape(1, 3))
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    kinds = list(MEMBER_KINDS)
    return {
        "kind_names": kinds,
        "kind_colors": [KIND_COLORS[k] for k in kinds],
        "kinds": [kinds.index(k) for k in mem.kind],
        "labels": list(mem.label),
        "times": np.round(t, 6).tolist(),
        "frames": segs.tolist(),
        "tip": np.round(pose.tip, 3).tolist(),
        "clearance": [float(c) if np.isfinite(c) else None for c in clear],
        "tip_path": np.round(tip_path, 3).tolist(),
        "obstacles": [_obstacle_dict(ob) for ob in scene.obstacles],
        "target": None if target is None else np.asarray(target, dtype=float).tolist(),
        "center": (0.5 * (lo + hi)).tolist(),
        "scale": float(max(np.max(hi - lo), 1e-9)),
        "autoplay": len(t) > 1,
    }


def viewer_html(scene: Scene, motion=None, target=None, *, title: str = "vgt viewer", **kw) -> str:
    """The viewer as one HTML string; see :func:`write_viewer_html`."""
    pkg = resources.files("vgt.viz")
    template = (pkg / "viewer.html").read_text(encoding="utf-8")
    script = (pkg / "viewer.js").read_text(encoding="utf-8")
    data = json.dumps(viewer_data(scene, motion, target, **kw), separators=(",", ":"))
    data = data.replace("</", "<\\/")  # never close the script element early
    return (
        template.replace("__VGT_TITLE__", html.escape(title))
        .replace("__VGT_SCRIPT__", script)
        .replace("__VGT_DATA__", data)
    )


def write_viewer_html(
    path: str | Path,
    scene: Scene,
    motion=None,
    target=None,
    *,
    title: str = "vgt viewer",
    max_frames: int = 600,
) -> Path:
    """Write the self-contained viewer (inline data and script, no network request).

    Parameters
    ----------
    path : str or Path
        Output ``.html`` file.
    scene : Scene
        Arm and obstacles.
    motion : Motion or array of shape (n, 3), optional
        The sampled motion to play, or one configuration to show; default the
        scene's start configuration.
    target : array_like, shape (3,), optional
        Tip target (world frame, length unit), drawn as a cross.
    title : str
        Page title.
    max_frames : int
        At most this many animation frames (the tip path keeps every sample).

    Returns
    -------
    Path
        The file written.
    """
    out = Path(path)
    out.write_text(
        viewer_html(scene, motion, target, title=title, max_frames=max_frames), encoding="utf-8"
    )
    return out
