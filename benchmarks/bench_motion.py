"""Detours and tip-path tracking: duration against the bound, planning time, tip deviation.

Run ``python -m benchmarks.bench_motion`` from the repository root (``--quick``: fewer
detour scenes, tracking for 3 and 10 modules only). Needs the ``motion`` extra.

*Detours.* The paper's arm with one sphere on the straight move from
mid-stroke to a bent goal (clearance 5, member radius 10; the tests' scenes),
and chains of n = 3..6 paper modules from mid-stroke to modules 1-2 bent, with
1-3 obstacles (a sphere, a capsule, a box: :data:`CHAIN_OBSTACLES`) on the
straight move (a case whose start or goal is not clear, or whose straight
move is, is left out). Two planners, in this process, from the same start
and goal:

- ``smooth``: :func:`vgt.motion.smooth_motion` (the compiled search of
  :mod:`vgt.kernels.detour`: RRT-Connect, shortcuts, pulls, over three
  seeds, the shortest in the max-norm; a C2 curve; the compiled TOPP-RA and
  bounded jerk), with its stage times (``info["stage_times_s"]``: the rest of
  the path search, the kernel's RRT-Connect, shortcuts and pulls, the final
  edge certificates, C2 fits with their curve certificates, timings,
  samples);
- ``ompl``: OMPL's RRT-Connect with the same compiled validator (the
  kernel's margin and continuous check), OMPL's shortcutting, then the same
  C2 curve and timing.

``ratio`` = duration / the straight move's time-optimal bound (1-DOF, jerk
limited, the actuator with the longest move); ``plan ms`` = wall time of the
whole call; ``x yard`` = that over the SLSQP rod yardstick
(:mod:`benchmarks.yardstick`, timed in this process just before each case,
median of 5 solves: ``yard ms``; issue 25's bar is 20).

*Tracking.* For n = 3, 10, 30 modules, the tip path is traced by a known
smooth actuator curve (seeded, no obstacles), 41 vertices; ``s/m`` = planning
time per metre of path (the scene's unit is mm), ``worst dev`` = largest tip
distance to the polyline on 20 000 samples of the trajectory, and the
trajectory's duration.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

import vgt
import vgt.scene
from vgt.motion import certify_segment, smooth_motion, track
from vgt.motion.clearance import unclear
from vgt.motion.sampling import sample_path
from vgt.motion.smooth import STAGES
from vgt.motion.tip_path import TipPath

from benchmarks.yardstick import yardstick
from tests.support.motion_scenes import GOAL, detour_scene

OFFSETS = {
    "near miss +x": ((100.0, 0, 0), 60.0),
    "side -y": ((0.0, -120, 0), 60.0),
    "side +y": ((0.0, 120, 0), 60.0),
    "above +z": ((0.0, 0, 120), 60.0),
}

#: Obstacles of the chain cases: (kind, node counted from the tip, offset from that node's
#: position half way along the straight move).
CHAIN_OBSTACLES = (
    ("sphere", 1, (0.0, -120.0, 0.0)),
    ("capsule", 2, (0.0, 0.0, 120.0)),
    ("box", 2, (0.0, 0.0, -120.0)),
)


def chain_case(n: int, count: int):
    """``n`` paper modules (clearance 5, member radius 10), mid-stroke to modules 1-2 bent,
    the first ``count`` of :data:`CHAIN_OBSTACLES` on the straight move: (scene, start, goal)."""
    base = chain_scene(n)
    sc = replace(base, planner=replace(base.planner, clearance=5.0, member_radius=10.0))
    start = sc.start_actuators
    goal = np.full((n, 3), 579.1)
    goal[:2] = [520.0, 640.0, 640.0]
    mid = vgt.fk(sc, 0.5 * (start + goal)).nodes
    obstacles = []
    for kind, back, offset in CHAIN_OBSTACLES[:count]:
        c = mid[n - back] + np.asarray(offset)
        up = np.array([0.0, 0.0, 60.0])
        if kind == "sphere":
            obstacles.append(vgt.Sphere(c, 60.0))
        elif kind == "capsule":
            obstacles.append(vgt.Capsule(c - up, c + up, 40.0))
        else:
            obstacles.append(vgt.Box(c, [50.0, 50.0, 50.0]))
    return replace(sc, obstacles=tuple(obstacles)), start, goal


def _timed(fun):
    t0 = time.perf_counter()
    try:
        out = fun()
    except vgt.PlanningError as err:
        return None, time.perf_counter() - t0, str(err)
    return out, time.perf_counter() - t0, ""


def _cases(quick: bool):
    """(name, scene, start, goal) of the detour table."""
    out = []
    for name in list(OFFSETS)[: 2 if quick else None]:
        sc = detour_scene(*OFFSETS[name])
        out.append((f"paper {name}", sc, sc.start_actuators, GOAL))
    for n in (3, 5) if quick else (3, 4, 5, 6):
        for count in (1, 2, 3):
            sc, a, b = chain_case(n, count)
            if unclear(sc, a) or unclear(sc, b) or certify_segment(sc, a, b).certified:
                continue  # an obstacle on the start or goal, or no detour needed
            out.append((f"n={n} {count} obst.", sc, a, b))
    return out


def detours(quick: bool, yard: float) -> None:
    print(
        "Detours: smooth_motion (compiled RRT-Connect, shortcuts, pulls, waypoint optimisation;\n"
        "C2 curve, TOPP-RA, bounded jerk) and OMPL RRT-Connect with the same compiled validator,\n"
        f"shortcut, then the same curve and timing; yardstick {yard * 1e3:.2f} ms at the start,\n"
        "timed again (5 solves) before each case for its x yard; stage times in ms"
    )
    head = ("ratio", "plan ms", "x yard", "yard ms", *STAGES)
    print(f"{'case':22s} " + " ".join(f"{h:>8s}" for h in head) + " | ompl: ratio  plan ms  x yard")
    notes, chain, chain_ompl = [], [], []
    ratios = []
    for name, scene, start, goal in _cases(quick):
        yard = yardstick(5)  # beside each case: the load on the machine moves
        smooth, t_smooth, why = _timed(
            lambda sc=scene, a=start, b=goal: smooth_motion(sc, a, b, sampling=False)
        )

        def ompl(scene=scene, start=start, goal=goal):
            path = sample_path(scene, start, goal, time_limit=10.0)
            return smooth_motion(scene, start, goal, path=path)

        rrt, t_rrt, why_rrt = _timed(ompl)
        if smooth is not None:
            st = smooth.info["stage_times_s"]
            cells = [f"{smooth.duration / smooth.time_optimal_bound:8.3f}",
                     f"{t_smooth * 1e3:8.1f}", f"{t_smooth / yard:8.1f}", f"{yard * 1e3:8.2f}",
                     *(f"{st[k] * 1e3:8.1f}" for k in STAGES)]  # fmt: skip
        else:
            cells = [f"{'failed':>8s}", f"{t_smooth * 1e3:8.1f}", f"{t_smooth / yard:8.1f}",
                     f"{yard * 1e3:8.2f}"]  # fmt: skip
            cells += [f"{'':>8s}"] * len(STAGES)
            notes.append(f"  {name}, smooth: {why[:150]}")
        ratio = f"{rrt.duration / rrt.time_optimal_bound:11.3f}" if rrt else f"{'failed':>11s}"
        tail = f"{ratio} {t_rrt * 1e3:8.1f} {t_rrt / yard:7.1f}"
        if rrt is None:
            notes.append(f"  {name}, ompl: {why_rrt[:150]}")
        print(f"{name:22s} " + " ".join(cells) + " |" + tail)
        if name.startswith("n="):
            chain.append(t_smooth / yard)
            chain_ompl.append(t_rrt / yard)
            if smooth is not None:
                ratios.append(smooth.duration / smooth.time_optimal_bound)
    if chain:
        print(
            f"chain cases (n = 3-6, 1-3 obstacles): median x yard {np.median(chain):.1f} "
            f"(ompl {np.median(chain_ompl):.1f}), max {max(chain):.1f} (ompl {max(chain_ompl):.1f})"
        )
    if ratios:
        within = sum(r <= 1.15 for r in ratios)
        print(
            f"chain cases: median ratio {np.median(ratios):.3f}, max {max(ratios):.3f}, "
            f"{within} of {len(ratios)} within 1.15"
        )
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


def tracking(sizes, yard: float) -> None:
    print("\nTracking (no obstacles; path traced by a smooth actuator curve, 41 vertices)")
    stages = ("approach", "geometry", "timing", "samples")
    cols = ("path m", "plan s", "x yard", "s/m", "worst dev", "duration s", "status", *stages)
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
        nums = (metres, dt, dt / yard, dt / metres, dev, traj.duration)
        st = traj.info["stage_times_s"]
        print(f"{n:4d} " + " ".join(f"{x:10.4g}" for x in nums) + f" {traj.status:>10s} "
              + " ".join(f"{st[k]:10.3f}" for k in stages))  # fmt: skip


def ik_steps(sizes, yard: float) -> None:
    """Tracking's differential-IK step (``Servo.step_from``, the servo's compiled tick): us."""
    import statistics

    from vgt.motion.servo import Servo, ServoOptions

    print("\nTracking's step (Servo.step_from, 5 mm tip move, from rest): median us of 50")
    print(f"{'n':>4s} {'us':>10s} {'x yard':>10s}")
    for n in sizes:
        scene = chain_scene(n)
        q = curve_family(n, [0.5])[0]
        target = vgt.fk(scene, q).tip + np.array([4.0, 3.0, 0.0])
        lo, hi = scene.module.stroke
        step = 0.02 * (hi - lo)
        limits = vgt.scene.MotionLimits(step, 2.0 * step, scene.motion.max_jerk)
        servo = Servo(replace(scene, motion=limits), q, 1.0, ServoOptions(xi=0.5))
        within = 0.15 * scene.module.batten
        times = []
        for _ in range(50):
            t0 = time.perf_counter()
            servo.step_from(q, target, None, within)
            times.append(time.perf_counter() - t0)
        us = statistics.median(times) * 1e6
        print(f"{n:4d} {us:10.1f} {us * 1e-6 / yard:10.4f}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--detours-only", action="store_true")
    parser.add_argument("--tracking-only", action="store_true")
    args = parser.parse_args(argv)
    warm, a, b = chain_case(3, 1)  # imports, numba caches: not timed
    smooth_motion(warm, a, b, sampling=False, raise_on_failure=False)
    yard = yardstick()
    if not args.tracking_only:
        detours(args.quick, yard)
    if args.detours_only:
        return
    tracking((3, 10) if args.quick else (3, 10, 30), yard)
    ik_steps((3, 10) if args.quick else (3, 10, 30), yard)


if __name__ == "__main__":
    main()
