"""Detours and tip-path tracking: duration against the bound, planning time, tip deviation.

Run ``python -m benchmarks.bench_motion`` from the repository root (``--quick``: fewer
detour scenes, tracking for 3 and 10 modules only). Needs the ``motion`` extra.

*Detours.* Each scene puts one sphere on the straight move from mid-stroke to
a bent goal of the paper's arm (clearance 5, member radius 10). Three planners,
in this process, from the same start and goal:

- ``stops``: :func:`vgt.motion.plan_motion` (waypoints by SLSQP on
  finite-difference Jacobians, Ruckig per edge, at rest at every waypoint);
- ``smooth``: :func:`vgt.motion.smooth_motion` (waypoints by SLSQP with exact
  Jacobians, ranked by smooth duration; a C2 curve; TOPP-RA and bounded jerk);
- ``ompl``: RRT-Connect with the continuous check as motion validator, OMPL's
  shortcutting, then the same C2 curve and timing as ``smooth``.

``ratio`` = duration / the straight move's time-optimal bound (1-DOF, jerk
limited, the actuator with the longest move); ``plan s`` = wall time of the
whole planning call.

*Tracking.* For n = 3, 10, 30 modules, the tip path is traced by a known
smooth actuator curve (seeded, no obstacles), 41 vertices; ``s/m`` = planning
time per metre of path (the scene's unit is mm), ``worst dev`` = largest tip
distance to the polyline on 20 000 samples of the trajectory, and the
trajectory's duration.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import vgt
import vgt.scene
from vgt.motion import plan_motion, smooth_motion, track
from vgt.motion.sampling import sample_path
from vgt.motion.tip_path import TipPath

from tests.support.motion_scenes import GOAL, detour_scene

OFFSETS = {
    "near miss +x": ((100.0, 0, 0), 60.0),
    "side -y": ((0.0, -120, 0), 60.0),
    "side +y": ((0.0, 120, 0), 60.0),
    "above +z": ((0.0, 0, 120), 60.0),
}


def _timed(fun):
    t0 = time.perf_counter()
    try:
        out = fun()
    except vgt.PlanningError as err:
        return None, time.perf_counter() - t0, str(err)
    return out, time.perf_counter() - t0, ""


def detours(names) -> None:
    print("Detours (paper arm, one sphere on the straight move; v 20, a 40, j 200)")
    print(
        f"{'scene':14s} {'bound s':>8s} | "
        + " | ".join(f"{p:>19s}" for p in ("stops", "smooth", "ompl"))
    )
    print(f"{'':14s} {'':>8s} | " + " | ".join(f"{'ratio':>8s} {'plan s':>10s}" for _ in range(3)))
    notes = []
    for name in names:
        scene = detour_scene(*OFFSETS[name])
        start = scene.start_actuators
        stops, t_stops, _ = _timed(lambda sc=scene, q=start: plan_motion(sc, q, GOAL, rate_hz=50))
        smooth, t_smooth, _ = _timed(
            lambda sc=scene, q=start: smooth_motion(sc, q, GOAL, sampling=False)
        )

        def ompl(scene=scene, start=start):
            path = sample_path(scene, start, GOAL, time_limit=10.0)
            return smooth_motion(scene, start, GOAL, path=path)

        rrt, t_rrt, why = _timed(ompl)
        bound = (smooth or rrt).time_optimal_bound if (smooth or rrt) else float("nan")
        cells = []
        for res, t in ((stops, t_stops), (smooth, t_smooth), (rrt, t_rrt)):
            ratio = f"{res.duration / bound:8.3f}" if res is not None else f"{'failed':>8s}"
            cells.append(f"{ratio} {t:10.2f}")
        print(f"{name:14s} {bound:8.3f} | " + " | ".join(cells))
        if rrt is None:
            notes.append(f"  {name}, ompl: {why[:150]}")
    print("\n".join(notes))


def curve_family(n: int, u, seed: int = 7):
    """A smooth actuator curve of n modules (seeded): mid-stroke plus a drift and a bump."""
    rng = np.random.default_rng(seed)
    drift = rng.uniform(-35.0, 35.0, (n, 3))
    bump = rng.uniform(-20.0, 20.0, (n, 3))
    u = np.asarray(u, dtype=float)[:, None, None]
    return 579.11 + u * drift + np.sin(np.pi * u) * bump


def chain_scene(n: int):
    """The paper's module, ``n`` of them, no obstacles."""
    m = vgt.paper_example().module
    return vgt.scene.scene_from_dict({
        "module": {"batten": m.batten, "longeron": m.longeron, "joint_offset": m.joint_offset,
                   "actuator_min": m.actuator_min, "actuator_max": m.actuator_max},
        "chain": {"modules": n},
    })  # fmt: skip


def tracking(sizes) -> None:
    print("\nTracking (no obstacles; path traced by a smooth actuator curve, 41 vertices)")
    cols = ("path m", "plan s", "s/m", "worst dev", "duration s", "status")
    print(f"{'n':>4s} " + " ".join(f"{c:>10s}" for c in cols))
    for n in sizes:
        scene = chain_scene(n)
        path = vgt.fk(scene, curve_family(n, np.linspace(0.0, 1.0, 41))).tip
        tp = TipPath(path)
        t0 = time.perf_counter()
        traj = track(scene, path, rate_hz=20)
        dt = time.perf_counter() - t0
        t = np.linspace(traj.info["track_start_s"], traj.duration, 20_000)
        tips = vgt.fk(scene, traj.at(t)[0]).tip
        dev = tp.closest(tips)[0].max()
        metres = tp.length / 1000.0
        nums = (metres, dt, dt / metres, dev, traj.duration)
        print(f"{n:4d} " + " ".join(f"{x:10.4g}" for x in nums) + f" {traj.status:>10s}")


def qp_solvers(sizes) -> None:
    """One differential-IK step's time per qpsolvers backend, and its agreement with the default."""
    import qpsolvers

    from vgt.motion import diff_ik
    from vgt.motion.diff_ik import ik_step

    wanted = (diff_ik.DEFAULT_SOLVER, "piqp", "proxqp", "clarabel", "osqp")
    solvers = [s for s in wanted if s in qpsolvers.available_solvers]
    print(
        "\nDifferential-IK step QP (one step, 5 mm tip move): ms per step "
        f"(max |dq - {diff_ik.DEFAULT_SOLVER}|)"
    )
    print(f"{'n':>4s} " + " ".join(f"{x:>20s}" for x in solvers))
    for n in sizes:
        scene = chain_scene(n)
        q = curve_family(n, [0.5])[0]
        target = vgt.fk(scene, q).tip + np.array([4.0, 3.0, 0.0])
        ref = ik_step(scene, q, target, max_step=3.0).dq
        cells = []
        for solver in solvers:
            ik_step(scene, q, target, max_step=3.0, solver=solver)
            elapsed = 0.0
            for _ in range(20):
                diff_ik._CACHE.clear()  # time the Jacobians too, not the reused linearisation
                t0 = time.perf_counter()
                dq = ik_step(scene, q, target, max_step=3.0, solver=solver).dq
                elapsed += time.perf_counter() - t0
            ms = elapsed / 20 * 1e3
            cells.append(f"{ms:8.2f} ({np.abs(dq - ref).max():8.1e})")
        print(f"{n:4d} " + " ".join(f"{c:>20s}" for c in cells))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    names = list(OFFSETS)[:2] if args.quick else list(OFFSETS)
    detours(names)
    tracking((3, 10) if args.quick else (3, 10, 30))
    qp_solvers((3, 10) if args.quick else (3, 10, 30))


if __name__ == "__main__":
    main()
