"""The real-time servo's step against the SLSQP rod yardstick, in one process.

Run ``python -m benchmarks.bench_servo [--quick] [--limits] [--sizes N ...]`` from the
repository root.

``--limits``: the six seeded random streams of ``tests/test_servo.py`` and its
fast slide into a corner (:func:`corner_scene`): emergency steps, the largest
change of a step over the acceleration limit (second differences of the
commands), the least clearance over the required one, and the step times.

For n = 3, 6, 10 and 30 modules of the paper's arm (actuators at 40 per s and
200 per s^2, clearance 5, member radius 10) a target is streamed at 500 Hz
around a circle through the start tip (plane y-z, radius 250, 350 per s,
ramped up over 0.5 s); a sphere sits just inside the circle near its top (the
dampers engage there) and a second one beside the middle of the arm. Every
``servo.step`` is timed (``time.perf_counter``) with each QP solver of
``ServoOptions.solver``: ``daqp`` (the default) and ``dual`` (the planner's
Goldfarb-Idnani kernel). The first 20 ticks are warm-up (not timed).

The yardstick (:mod:`benchmarks.yardstick`: scipy SLSQP on the paper's rod
problem (17), 3 modules) is timed in the same process before and after, and
the ratios are step / yardstick (the median of the two yardstick runs). The
goals of issue 25: for 6 modules the median step <= 0.06 x the yardstick and
the p99 <= 0.25 x. Each stream runs ``--repeats`` times: ``median`` and
``p99`` are over every tick of every run, ``p99best`` the p99 of each tick's
fastest run (the step's own tail, without preemptions by other jobs). Also
printed: the largest tip error (the first sphere stops the tip: it falls
behind there), the least clearance (the servo's own measure), the most
member x obstacle pairs a tick measured and the most self pairs (``self``,
counted outside the timer).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import vgt
from vgt.motion.servo import Servo, ServoOptions

RATE = 500.0
#: The SLSQP rod yardstick (:mod:`benchmarks.yardstick`).
YARDSTICK = Path(__file__).with_name("yardstick.py")


def load_yardstick(path: Path):
    """The ``yardstick`` function of a yardstick file (default :mod:`benchmarks.yardstick`)."""
    spec = importlib.util.spec_from_file_location("yardstick", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"no yardstick at {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.yardstick


def scene_of(n: int):
    """The benchmark scene of ``n`` modules and its stream of targets (k, 3)."""
    base = vgt.paper_example()
    planner = replace(base.planner, clearance=5.0, member_radius=10.0)
    motion = replace(base.motion, max_velocity=40.0, max_acceleration=200.0)
    free = replace(base, n_modules=n, paper=replace(base.paper, weights=0.01), obstacles=(),
                   planner=planner, motion=motion)  # fmt: skip
    pose = vgt.fk(free, free.start_actuators)
    tip0 = pose.tip
    t = np.arange(1, int(3.0 * RATE) + 1) / RATE
    ramp, speed, radius = 0.5, 350.0, 250.0
    arc = np.where(t < ramp, speed * (t**3 / ramp**2 - t**4 / (2 * ramp**3)),
                   speed * (t - ramp / 2))  # fmt: skip
    phi = arc / radius
    targets = tip0 + radius * np.column_stack([0 * phi, np.sin(phi), np.cos(phi) - 1])
    top = targets[np.argmax(targets[:, 1])]
    middle = pose.nodes[n // 2 - 1] if n > 1 else pose.nodes[0]
    spheres = (
        vgt.Sphere(top + np.array([-60.0, 0.0, -200.0]), 120.0),
        vgt.Sphere(middle + np.array([0.0, 0.0, 480.0]), 100.0),
    )
    return replace(free, obstacles=spheres), targets


def corner_scene():
    """A fast slide into a corner at the paper's limits (20 per s, 40 per s^2) and its targets.

    The paper's arm (clearance 5, member radius 10); a wall 52 in front of the
    end plate, a second box across the slide 372 along it; the target goes
    along the wall, into it and into the corner at 370 per s for 1.5 s, then
    holds (1200 ticks at 500 Hz).
    """
    base = vgt.paper_example()
    planner = replace(base.planner, clearance=5.0, member_radius=10.0)
    motion = replace(base.motion, max_velocity=20.0, max_acceleration=40.0)
    scene0 = replace(base, obstacles=(), planner=planner, motion=motion)
    tip0 = vgt.fk(scene0, scene0.start_actuators).tip
    x = np.array([1.0, 0.0, 0.0])
    u = np.array([0.0, np.cos(5.87), np.sin(5.87)])  # the slide
    w = np.cross(x, u)
    wall = vgt.Box(tip0 + 152.0 * x, np.array([100.0, 2000.0, 2000.0]), np.eye(3))
    across = vgt.Box(tip0 + 872.0 * u - 300.0 * x, np.array([500.0, 1500.0, 600.0]),
                     np.column_stack([u, w, x]))  # fmt: skip
    d = u + 0.16 * x - 0.085 * w  # into the wall, along it, into the corner
    d /= np.linalg.norm(d)
    t = np.arange(1, 1201) / RATE
    targets = tip0 + (370.0 * np.minimum(t, 1.5))[:, None] * d
    return replace(scene0, obstacles=(wall, across)), targets


def random_streams():
    """``tests/test_servo.py``'s six seeded random scenes: (name, scene, start, targets)."""
    from tests.support.physical_oracle import random_case

    out = []
    for seed in range(6):
        rng = np.random.default_rng(1000 + seed)
        case = random_case(rng, n_modules=int(rng.integers(3, 7)))
        g = case.scene.module
        other = rng.uniform(g.actuator_min, g.actuator_max, (case.scene.n_modules, 3))
        tip_a = vgt.fk(case.scene, case.witness).tip
        tip_b = vgt.fk(case.scene, other).tip
        s = np.linspace(0.0, 1.0, 500)[:, None]
        targets = np.vstack([tip_a + s * (tip_b - tip_a), np.repeat(tip_b[None], 500, axis=0)])
        out.append((f"random {seed}", case.scene, case.witness, targets))
    return out


def limits_table(yardstick) -> None:
    """Emergency steps, the largest step change / ``amax h^2`` (by differences of the
    commands), the least clearance over the required one and the step times (median,
    p99 / yardstick) of the six random streams and the corner slide."""
    scene, targets = corner_scene()
    streams = [*random_streams(), ("corner", scene, scene.start_actuators, targets)]
    ys = yardstick()
    print(f"yardstick {ys * 1e3:.3f} ms; load average {os.getloadavg()[0]:.2f}")
    print(f"{'stream':>9} {'n':>2} {'emerg':>5} {'max dd/a':>8} {'clear-req':>9} "
          f"{'med/ys':>7} {'p99/ys':>7}")  # fmt: skip
    for name, sc, start, tg in streams:
        servo = Servo(sc, start=start, rate_hz=RATE)
        times, cmds = [], []
        for p in tg:
            t0 = time.perf_counter()
            cmds.append(servo.step(p))
            times.append(time.perf_counter() - t0)
        act = np.array([c.actuators for c in cmds])
        lengths = np.concatenate([start[None], start[None], act])
        change = np.abs(np.diff(lengths, 2, axis=0)).max() / (sc.motion.max_acceleration / RATE**2)
        emerg = sum(not c.acceleration_kept for c in cmds)
        clear = min(c.clearance for c in cmds) - sc.planner.clearance
        print(f"{name:>9} {sc.n_modules:>2} {emerg:>5} {change:>8.2f} {clear:>9.3f} "
              f"{np.median(times) / ys:>7.3f} {np.percentile(times, 99) / ys:>7.3f}")  # fmt: skip


def run_servo(
    scene, targets, solver: str, repeats: int, warm: int = 20, self_pairs: bool = True
) -> dict:
    """Time every step of ``repeats`` runs of one stream; the errors, clearance and rows seen.

    ``self_pairs``: also count the self pairs each tick measures (``Servo._self_rows``,
    called again after the timed step).

    The servo is deterministic, so each run makes the same commands: the
    per-tick minimum over the runs is the step's own time without the
    preemptions by other jobs (on this shared machine a preempted tick takes
    one scheduler slice, about 4 ms, longer).
    """
    runs = []
    for _ in range(repeats):
        servo = Servo(scene, rate_hz=RATE, options=ServoOptions(solver=solver))
        times, err, clear, pairs, own = [], 0.0, np.inf, 0, 0
        for k, p in enumerate(targets):
            t0 = time.perf_counter()
            cmd = servo.step(p)
            dt = time.perf_counter() - t0
            if k >= warm:
                times.append(dt)
            err = max(err, cmd.tip_error)
            clear = min(clear, cmd.clearance)
            pairs = max(pairs, len(servo._pt.pairs))
            if self_pairs:  # what the next tick measures, counted outside the timer
                own = max(own, len(servo._self_rows(servo._pt)[1]))
        runs.append(times)
    a = np.array(runs)
    best = a.min(axis=0)
    return {
        "median": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "p99_best": float(np.percentile(best, 99)),
        "err": err,
        "clear": clear,
        "pairs": pairs,
        "self": own,
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="n = 3 and 6 only, one run each")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each stream (default 3)")
    parser.add_argument("--yardstick", type=Path, default=YARDSTICK, help="yardstick.py")
    parser.add_argument("--limits", action="store_true", help="the emergency steps' table")
    parser.add_argument("--sizes", type=int, nargs="+", help="chain lengths (3 6 10 30)")
    args = parser.parse_args(argv)
    yardstick = load_yardstick(args.yardstick)
    if args.limits:
        limits_table(yardstick)
        return
    sizes = args.sizes or ((3, 6) if args.quick else (3, 6, 10, 30))
    before = yardstick()
    results = {}
    for n in sizes:
        scene, targets = scene_of(n)
        for solver in ("daqp", "dual"):
            results[n, solver] = run_servo(
                scene, targets, solver, 1 if args.quick else args.repeats
            )
    after = yardstick()
    ys = statistics.median([before, after])
    print(f"yardstick (SLSQP rod problem, 3 modules): {before * 1e3:.3f} ms before, "
          f"{after * 1e3:.3f} ms after; ratios against {ys * 1e3:.3f} ms")  # fmt: skip
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    head = f"{'n':>3} {'solver':>6} {'median us':>10} {'p99 us':>9} {'p99best':>8}"
    print(
        head + f" {'med/ys':>7} {'p99/ys':>7} {'best/ys':>7} {'err':>7} {'clear':>6} {'pairs':>5}"
        f" {'self':>5}"
    )
    for (n, solver), r in results.items():
        print(
            f"{n:>3} {solver:>6} {r['median'] * 1e6:>10.1f} {r['p99'] * 1e6:>9.1f} "
            f"{r['p99_best'] * 1e6:>8.1f} {r['median'] / ys:>7.3f} {r['p99'] / ys:>7.3f} "
            f"{r['p99_best'] / ys:>7.3f} {r['err']:>7.2f} {r['clear']:>6.2f} {r['pairs']:>5d}"
            f" {r['self']:>5d}"
        )
    six = results.get((6, "daqp"))
    if six is not None:
        med = "met" if six["median"] <= 0.06 * ys else "MISSED"
        raw = "met" if six["p99"] <= 0.25 * ys else "MISSED"
        best = "met" if six["p99_best"] <= 0.25 * ys else "MISSED"
        print(f"issue 25 bars, 6 modules: median <= 0.06x {med}; p99 <= 0.25x {raw} "
              f"(per-tick best of the runs: {best})")  # fmt: skip


if __name__ == "__main__":
    main()
