"""vgt: kinematics and motion planning of variable-geometry-truss manipulators.

The public API::

    import vgt
    scene = vgt.paper_example()
    kin = vgt.fk(scene, actuators)     # .nodes (n, 3), .rotations (n, 3, 3), .tip
    act = vgt.ik(scene, nodes)         # (n, 3)
    res = vgt.plan(scene, target=(2433, -85, 100), method="paper")   # or "default"
    res = vgt.plan(scene, target, options=vgt.DefaultOptions(solver="slsqp"))
    traj = vgt.track(scene, path)      # path (k, 3) or (k, 6): the tip along a polyline
    st = vgt.statics(scene, actuators, force=(0, 0, -2000))   # loads: forces, compliance
    servo = vgt.servo(scene, rate_hz=500.0)   # real time: cmd = servo.step(tip), once per tick
    ws = vgt.workspace(scene, box=(1800, -500, -500, 2700, 500, 500), step=50, out="map")
    sw = vgt.sweep(scene, {"longeron": [450, 475]}, box=(...), samples=10000, out="sweep")
"""

from __future__ import annotations

from ._version import __version__ as __version__
from .api import fk, ik, plan, servo, track
from .chain import ChainPose
from .errors import (
    AssemblyError,
    GeometryError,
    InputError,
    PlanningError,
    RunMismatchError,
    SceneError,
    UnreachableError,
    VGTError,
)
from .geometry import ModuleGeometry
from .loads import StaticsResult, statics
from .mapping import sweep, workspace
from .obstacles import Box, Capsule, Sphere
from .planning.options import DefaultOptions, PaperOptions
from .scene import Loads, MotionLimits, PaperModel, PlannerOptions, Scene, load_scene, paper_example

__all__ = [
    "AssemblyError",
    "Box",
    "Capsule",
    "ChainPose",
    "DefaultOptions",
    "GeometryError",
    "InputError",
    "Loads",
    "ModuleGeometry",
    "MotionLimits",
    "PaperModel",
    "PaperOptions",
    "PlannerOptions",
    "PlanningError",
    "RunMismatchError",
    "Scene",
    "SceneError",
    "Sphere",
    "StaticsResult",
    "UnreachableError",
    "VGTError",
    "fk",
    "ik",
    "load_scene",
    "paper_example",
    "plan",
    "servo",
    "statics",
    "sweep",
    "track",
    "workspace",
]
