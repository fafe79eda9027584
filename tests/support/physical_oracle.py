"""Independent check of physical plans, and seeded random scenes with a known way around.

Imported by the tests of the default planner and the benchmarks; not a test file.

The check uses none of the planner's geometry: the planned actuator lengths go
through :func:`truss_oracle.solve_truss_chain` (a truss solved from member
lengths alone), and every member of *that* truss is measured against every
obstacle by a brute-force search written here: the signed distance of a point
to a sphere, capsule or box is a few lines; along a segment it is a convex
function of the parameter (the shapes are convex), so the smallest of a dense
sampling, polished by bounded scalar minimisation (scipy) in the bracket of
the best sample, is its minimum. The hard end-plate normal goal is judged
on the oracle truss too: the normal of its last top triangle, turned away
from that module's middle joints. The random scenes' witnesses are cleared
with the same brute-force distances, not the library's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

import vgt
from vgt.scene import PaperModel, PlannerOptions, Scene

from tests.support.truss_oracle import solve_truss_chain

SAMPLES = 257


def point_sdf(obstacle, p: np.ndarray) -> np.ndarray:
    """Signed distance of points ``p`` (..., 3) to an obstacle, written independently."""
    if obstacle.kind == "sphere":
        return np.linalg.norm(p - obstacle.center, axis=-1) - obstacle.radius
    if obstacle.kind == "capsule":
        a, b = obstacle.a, obstacle.b
        ab = b - a
        t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
        return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1) - obstacle.radius
    q = (p - obstacle.center) @ obstacle.rotation  # box frame
    d = np.abs(q) - obstacle.half_extents
    outside = np.linalg.norm(np.maximum(d, 0.0), axis=-1)
    return outside + np.minimum(d.max(axis=-1), 0.0)


def segment_sdf_bruteforce(obstacle, seg: np.ndarray, floor: float = np.inf) -> np.ndarray:
    """Smallest signed distance along each segment ``seg`` (m, 2, 3): sampling + polish.

    The signed distance is 1-Lipschitz, so between samples ``h`` apart it is
    at least the smaller sample minus ``h / 2``; a segment whose bound clears
    ``floor`` keeps its sampled minimum (an upper bound within ``h / 2`` of
    the true one), every other one is polished by bounded scalar
    minimisation in the bracket of its best sample (the function is convex).
    """
    t = np.linspace(0.0, 1.0, SAMPLES)
    pts = seg[:, None, 0, :] + t[None, :, None] * (seg[:, None, 1, :] - seg[:, None, 0, :])
    vals = point_sdf(obstacle, pts)  # (m, SAMPLES)
    best = vals.min(axis=1)
    k = vals.argmin(axis=1)
    step = 1.0 / (SAMPLES - 1)
    half = 0.5 * step * np.linalg.norm(seg[:, 1] - seg[:, 0], axis=-1)
    for e in np.flatnonzero(best - half <= floor):
        lo, hi = max(0.0, t[k[e]] - step), min(1.0, t[k[e]] + step)
        a, b = seg[e, 0], seg[e, 1]
        res = minimize_scalar(
            lambda s, a=a, b=b: float(point_sdf(obstacle, a + s * (b - a))),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-12},
        )
        best[e] = min(best[e], float(res.fun))
    return best


@dataclass
class OracleCheck:
    tip_error: float
    min_clearance: float  # over members and obstacles, minus member radius
    stroke_margin: float
    n_members: int
    residual: float
    normal: np.ndarray  # end-plate normal of the oracle truss
    normal_error_deg: float  # angle to the scene's normal goal (NaN without one)

    def passes(self, scene: Scene, tol: float = 1e-6) -> bool:
        """Tip, clearance, stroke and, when the goal is hard, the end-plate normal."""
        opts = scene.planner
        normal_ok = True
        if opts.normal is not None and opts.normal_weight == 0.0:
            goal = np.asarray(opts.normal, dtype=float)
            cosang = float(self.normal @ goal / np.linalg.norm(goal))
            normal_ok = cosang >= np.cos(np.radians(opts.normal_tolerance_deg)) - tol
        return (
            self.tip_error <= tol
            and self.min_clearance >= opts.clearance - tol
            and self.stroke_margin >= -tol
            and normal_ok
        )


def end_plate_normal(sol) -> np.ndarray:
    """Unit normal (3,) of the oracle's last top triangle, away from its middle joints."""
    T = sol.top[-1]
    nvec = np.cross(T[1] - T[0], T[2] - T[0])
    nvec /= np.linalg.norm(nvec)
    return nvec if nvec @ (T.mean(axis=0) - sol.middle[-1].mean(axis=0)) > 0 else -nvec


def independent_check(scene: Scene, target, actuators) -> OracleCheck:
    """Tip error, member clearance and stroke margin from the truss oracle alone."""
    g = scene.module
    act = np.asarray(actuators, dtype=float)
    sol = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act)
    segs = sol.members().segments
    rad = scene.planner.member_radius
    floor = scene.planner.clearance + rad + 1e-3  # below it, distances are polished
    clear = np.inf
    for ob in scene.obstacles:
        clear = min(clear, float(segment_sdf_bruteforce(ob, segs, floor).min()) - rad)
    margin = float(np.minimum(act - g.actuator_min, g.actuator_max - act).min())
    tip_err = float(np.linalg.norm(sol.nodes[-1] - np.asarray(target, dtype=float)))
    normal = end_plate_normal(sol)
    nerr = np.nan
    if scene.planner.normal is not None:
        goal = np.asarray(scene.planner.normal, dtype=float)
        cosang = float(np.clip(normal @ goal / np.linalg.norm(goal), -1.0, 1.0))
        nerr = float(np.degrees(np.arccos(cosang)))
    return OracleCheck(tip_err, clear, margin, len(segs), sol.residual, normal, nerr)


# ----------------------------------------------------------------------------- random scenes


def cage_walls(center, inner: float, thick: float, rot) -> list:
    """Six boxes (thickness ``2 thick``) closing a cube of half side ``inner`` about ``center``.

    The cube's frame is ``rot`` (3, 3); the walls overlap at the edges, so the
    inside is enclosed. Shared with the benchmarks.
    """
    import vgt

    walls = []
    for axis in range(3):
        for side in (1.0, -1.0):
            half = np.full(3, inner + 2 * thick)
            half[axis] = thick
            offset = np.zeros(3)
            offset[axis] = side * (inner + thick)
            walls.append(vgt.Box(np.asarray(center) + rot @ offset, half, rot))
    return walls


def random_rotation(rng) -> np.ndarray:
    """A uniformly random proper rotation (3, 3) from ``rng``; shared with the benchmarks."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _clear_of(obstacle, segs, need) -> bool:
    """Every segment (m, 2, 3) at least ``need`` from ``obstacle`` (brute force, no vgt code)."""
    return float(segment_sdf_bruteforce(obstacle, segs, floor=need + 1e-3).min()) >= need


def oracle_segments(geom, actuators) -> np.ndarray:
    """Member end points (m, 2, 3) of the oracle truss solved from the member lengths alone."""
    sol = solve_truss_chain(geom.batten, geom.longeron, geom.joint_offset, actuators)
    return sol.members().segments


@dataclass
class RandomCase:
    scene: Scene
    target: np.ndarray
    witness: np.ndarray  # a feasible configuration (n, 3) hidden from the planner
    start_collides: bool


def random_case(rng, n_modules=None, kinds=("sphere", "capsule", "box")) -> RandomCase:
    """A seeded random scene with a reachable target and 1..5 obstacles across the path.

    The target is the tip of a random in-stroke configuration (the witness);
    each obstacle (sphere, capsule or box, at random) is centred near the
    straight line from the base to the target, where a straight arm would be,
    and shrunk until it clears the witness's truss by the required clearance
    plus 2 units, so every scene has at least one valid plan. ``kinds``
    restricts the shapes drawn (the default draws all three).
    """
    base = vgt.paper_example().module
    n = int(rng.integers(3, 9)) if n_modules is None else n_modules
    lo, hi = base.actuator_min, base.actuator_max
    w = hi - lo
    witness = rng.uniform(lo + 0.05 * w, hi - 0.05 * w, (n, 3))
    clearance = float(rng.choice([0.0, 5.0, 20.0]))
    radius = float(rng.uniform(0.0, 15.0))
    pose = vgt.chain.chain_fk(base, witness)
    target = pose.tip.copy()
    segs = oracle_segments(base, witness)
    need = clearance + radius + 2.0
    k = int(rng.integers(1, 6))
    obstacles = []
    tries = 0
    while len(obstacles) < k and tries < 60:
        tries += 1
        s = rng.uniform(0.2, 0.85)
        centre = s * target + rng.normal(scale=80.0, size=3)
        kind = rng.choice(list(kinds))
        size = rng.uniform(60.0, 260.0)
        for _ in range(12):
            if kind == "sphere":
                ob = vgt.Sphere(centre, size)
            elif kind == "capsule":
                axis = rng.normal(size=3)
                axis *= rng.uniform(0.5, 2.0) * size / np.linalg.norm(axis)
                ob = vgt.Capsule(centre - axis, centre + axis, 0.4 * size)
            else:
                ob = vgt.Box(centre, size * rng.uniform(0.3, 1.0, 3), random_rotation(rng))
            if _clear_of(ob, segs, need):
                break
            size *= 0.75
        else:
            continue
        if size >= 20.0:
            obstacles.append(ob)
    normal = None
    objective = "motion"
    u = rng.uniform()
    if u < 0.15:
        normal = pose.rotations[-1][:, 0]
    elif u < 0.3:
        objective = "paper"
    planner = PlannerOptions(
        clearance=clearance,
        member_radius=radius,
        normal=normal,
        normal_tolerance_deg=5.0,
        objective=objective,
    )
    scene = Scene(
        base,
        n,
        paper=PaperModel(weights=np.float64(0.01)),
        planner=planner,
        obstacles=tuple(obstacles),
    )
    start_segs = oracle_segments(base, scene.start_actuators)
    start_collides = any(not _clear_of(ob, start_segs, clearance + radius) for ob in obstacles)
    return RandomCase(scene, target, witness, start_collides)
