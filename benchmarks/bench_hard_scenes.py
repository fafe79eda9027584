"""The default planner on harder seeded scenes than the random ones of the tests.

Run ``python -m benchmarks.bench_hard_scenes [--n 20] [--seed 7] [--families a,b,c,d]``.

Every feasible scene is built from a hidden *witness*: a bent configuration
in the stroke (5% inset) whose tip is the target, made by the explicit chain
ik from a planar curve of chords (C, S or bump shaped, random plane); every
obstacle is sized or moved until it clears the witness's whole truss by the
required clearance plus the member radius plus a slack of at least 2 units,
so a valid plan is known to exist and every failure is the planner's.

Families:

``a`` narrow passage
    Two obstacles (spheres or box walls, facing each other) on either side of
    the witness at a middle module, each pushed in until it is within a few
    units of the witness's truss: the gap is the truss plus twice the
    clearance and a slack of 2..30; the target lies beyond them.
``b`` behind an obstacle
    A bump-shaped witness (its tip near the base's axis) and one obstacle
    (sphere, capsule or box) centred on the straight segment from the base to
    the target (40..80% of the way), as large as the witness allows (at least
    100 units), kept only if the straight start configuration collides with
    it: the straight arm would cross it; the witness goes around.
``c`` crowded
    5 to 8 obstacles of mixed shapes, centred near the straight segment and
    near the witness's nodes, each shrunk until it clears the witness.
``d`` unreachable (no valid plan exists, by construction)
    ``far``: target beyond ``1.05 n`` times the longest module chord (850);
    ``inside``: target inside a solid sphere or box that also holds the whole
    end plate; ``caged``: target inside a closed hollow box of six rotated
    slabs (the truss, connected from the base outside, must cross a wall).
    Must come back ``unreachable`` or ``infeasible``, never ``converged``.

For each family the table gives the count, success rate (for ``d``: the share
answered unreachable/infeasible), the status counts, the median and p90 time
per plan, and how many successes pass the independent truss-oracle check of
``tests/support/physical_oracle.py`` (a truss solved from member lengths alone,
brute-force distances).
"""

from __future__ import annotations

import argparse
import collections
import time
from dataclasses import dataclass

import numpy as np

import vgt
from vgt.chain import chain_fk, chain_ik
from vgt.distance import distances
from vgt.errors import VGTError
from vgt.scene import PaperModel, PlannerOptions, Scene
from vgt.truss import truss_members

FAMILIES = {
    "a": "narrow passage",
    "b": "behind obstacle",
    "c": "crowded (5-8)",
    "d": "unreachable",
}

#: Longest top-centre chord of one module of the paper's geometry (straight, all
#: actuators at their minimum); the tip of n modules is within n times it.
MAX_CHORD = 850.0


@dataclass
class HardCase:
    family: str
    kind: str  # sub-kind (shape pattern, obstacle kind, unreachable kind)
    scene: Scene
    target: np.ndarray
    witness: np.ndarray | None  # None: no valid plan exists
    start_collides: bool


def _base():
    return vgt.paper_example().module


def _perp_basis(t: np.ndarray, rng) -> tuple[np.ndarray, np.ndarray]:
    v = rng.normal(size=3)
    u = v - (v @ t) * t
    u /= np.linalg.norm(u)
    return u, np.cross(t, u)


def _random_rotation(rng) -> np.ndarray:
    from tests.support.physical_oracle import random_rotation

    return random_rotation(rng)


def bent_witness(rng, n: int, pattern: str | None = None):
    """A bent in-stroke configuration (n, 3) from a planar curve of chords, and its pattern.

    ``C``: every module turns the same way; ``S``: the second half turns back;
    ``bump``: first quarter one way, the middle half back, the last quarter
    again (the tip ends near the base's axis, the middle bulges out).
    """
    g = _base()
    lo, hi = g.actuator_min, g.actuator_max
    w = hi - lo
    pattern = pattern or str(rng.choice(["C", "S", "bump"]))
    for _ in range(200):
        amp = np.radians(rng.uniform(8.0, 18.0))
        if pattern == "C":
            sign = np.ones(n)
        elif pattern == "S":
            sign = np.where(np.arange(n) < n / 2, 1.0, -1.0)
        else:
            q = np.arange(n) / n
            sign = np.where((q < 0.25) | (q >= 0.75), 1.0, -1.0)
        alphas = sign * amp * rng.uniform(0.7, 1.0, n)
        chord = rng.uniform(770.0, 830.0, n)
        phi = rng.uniform(0.0, 2 * np.pi)
        e = np.array([0.0, np.cos(phi), np.sin(phi)])
        d = np.array([1.0, 0.0, 0.0])
        nodes, p, th = [], np.zeros(3), 0.0
        for a, c in zip(alphas, chord, strict=True):
            ang = th + 0.5 * a
            th += a
            p = p + c * (np.cos(ang) * d + np.sin(ang) * e)
            nodes.append(p)
        try:
            act = chain_ik(g, np.array(nodes))
        except VGTError:
            continue
        if np.all(act >= lo + 0.05 * w) and np.all(act <= hi - 0.05 * w):
            return act, pattern
    raise RuntimeError("no in-stroke witness found")


def _segs(g, act) -> np.ndarray:
    return truss_members(g, act).segments


def _dist(ob, segs) -> float:
    return float(distances([ob], segs[:, 0], segs[:, 1])[0].min())


def _planner(rng) -> PlannerOptions:
    return PlannerOptions(
        clearance=float(rng.choice([0.0, 5.0, 20.0])), member_radius=float(rng.uniform(0.0, 15.0))
    )


def _scene(g, n, planner, obstacles) -> Scene:
    return Scene(
        g,
        n,
        paper=PaperModel(weights=np.float64(0.01)),
        planner=planner,
        obstacles=tuple(obstacles),
    )


def _case(family, kind, g, n, planner, obstacles, target, witness) -> HardCase:
    scene = _scene(g, n, planner, obstacles)
    start = _segs(g, scene.start_actuators)
    need = planner.clearance + planner.member_radius
    collides = any(_dist(ob, start) < need for ob in obstacles)
    return HardCase(family, kind, scene, np.asarray(target, float), witness, collides)


def _scaled(ob, s: float, centre: np.ndarray):
    """The obstacle scaled by ``s`` about ``centre`` (its own centre)."""
    if isinstance(ob, vgt.Sphere):
        return vgt.Sphere(centre, s * ob.radius)
    if isinstance(ob, vgt.Capsule):
        return vgt.Capsule(
            centre + s * (ob.a - centre), centre + s * (ob.b - centre), s * ob.radius
        )
    return vgt.Box(centre, s * ob.half_extents, ob.rotation)


def _largest_clear(ob, centre, segs, need) -> tuple[object, float] | None:
    """The largest scaling (<= 1) of ``ob`` about ``centre`` clearing ``segs`` by ``need``."""
    if _dist(_scaled(ob, 1e-3, centre), segs) < need:
        return None
    lo, hi = 1e-3, 1.0
    if _dist(ob, segs) >= need:
        return ob, 1.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if _dist(_scaled(ob, mid, centre), segs) >= need:
            lo = mid
        else:
            hi = mid
    return _scaled(ob, lo, centre), lo


def _shape(rng, kind, centre, size, axes=None):
    if kind == "sphere":
        return vgt.Sphere(centre, size)
    if kind == "capsule":
        axis = rng.normal(size=3)
        axis *= rng.uniform(0.5, 2.0) * size / np.linalg.norm(axis)
        return vgt.Capsule(centre - axis, centre + axis, 0.4 * size)
    rot = _random_rotation(rng) if axes is None else axes
    return vgt.Box(centre, size * rng.uniform(0.3, 1.0, 3), rot)


def _wall_in(c, half, rot, u, side, segs, need):
    """Move the box wall along ``-side * u`` until it is within 0.5 of ``need`` of ``segs``."""
    for _ in range(40):
        box = vgt.Box(c, half, rot)
        d = _dist(box, segs)
        if need <= d <= need + 0.5:
            return box
        c = c - side * (d - need - 0.25) * u
    return None


def narrow_passage(rng) -> HardCase:
    """Family a: a gap a little wider than the truss at a middle module of the witness.

    ``spheres``: two large spheres facing each other across the witness;
    ``slit``: two thin walls (boxes across the witness's tangent, 1.5..3 km
    wide) leaving a slit between them; ``window``: four such walls leaving a
    square hole. Each obstacle is moved in until it is within ``slack``
    (2..30, plus at most 0.5) of the required clearance of the witness's truss.
    """
    g = _base()
    kind = str(rng.choice(["spheres", "slit", "window"]))
    for _ in range(500):
        n = int(rng.integers(4, 9))
        act, pattern = bent_witness(rng, n)
        planner = _planner(rng)
        segs = _segs(g, act)
        nodes = chain_fk(g, act).nodes
        j = int(rng.integers(1, n - 1))
        t = nodes[j + 1] - nodes[j - 1]
        t /= np.linalg.norm(t)
        u, w = _perp_basis(t, rng)
        p = 0.5 * (nodes[j] + nodes[j - 1]) if rng.uniform() < 0.5 else nodes[j]
        rot = np.column_stack([t, u, w])
        obstacles = []
        sides = [(u, 1.0), (u, -1.0)] + ([(w, 1.0), (w, -1.0)] if kind == "window" else [])
        for axis, side in sides:
            need = planner.clearance + planner.member_radius + rng.uniform(2.0, 30.0)
            if kind == "spheres":
                c = p + side * (rng.uniform(200.0, 500.0) + 450.0) * axis
                obstacles.append(vgt.Sphere(c, _dist(vgt.Sphere(c, 1e-9), segs) - need))
                continue
            thick = rng.uniform(30.0, 120.0)
            span = rng.uniform(1500.0, 3000.0)
            if axis is u:
                half = np.array([thick, span, span])
            else:  # the window's other pair, between the first two
                half = np.array([thick, 600.0, span])
            box = _wall_in(
                p + side * (half[1 if axis is u else 2] + 450.0) * axis,
                half,
                rot,
                axis,
                side,
                segs,
                need,
            )
            if box is None:
                break
            obstacles.append(box)
        else:
            return _case("a", f"{kind}/{pattern}", g, n, planner, obstacles, nodes[-1], act)
    raise RuntimeError("no narrow-passage scene found")


def behind_obstacle(rng) -> HardCase:
    """Family b: one obstacle on the straight segment to the target, as large as allowed."""
    g = _base()
    for _ in range(500):
        n = int(rng.integers(4, 9))
        act, pattern = bent_witness(rng, n, "bump")
        planner = _planner(rng)
        segs = _segs(g, act)
        target = chain_fk(g, act).tip
        centre = rng.uniform(0.4, 0.8) * target
        kind = str(rng.choice(["sphere", "capsule", "box"]))
        need = planner.clearance + planner.member_radius + 2.0
        got = _largest_clear(_shape(rng, kind, centre, 900.0), centre, segs, need)
        if got is None:
            continue
        ob, s = got
        case = _case("b", f"{kind}/{pattern}", g, n, planner, [ob], target, act)
        if 900.0 * s >= 100.0 * (2.5 if kind != "sphere" else 1.0) and case.start_collides:
            return case
    raise RuntimeError("no behind-obstacle scene found")


def crowded(rng) -> HardCase:
    """Family c: 5 to 8 mixed obstacles near the straight path and the witness."""
    g = _base()
    n = int(rng.integers(3, 9))
    if rng.uniform() < 0.5:
        act, pattern = bent_witness(rng, n)
    else:
        lo, hi = g.actuator_min, g.actuator_max
        act = rng.uniform(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo), (n, 3))
        pattern = "random"
    planner = _planner(rng)
    segs = _segs(g, act)
    nodes = chain_fk(g, act).nodes
    target = nodes[-1]
    need = planner.clearance + planner.member_radius + 2.0
    k = int(rng.integers(5, 9))
    obstacles, tries = [], 0
    while len(obstacles) < k and tries < 400:
        tries += 1
        if rng.uniform() < 0.5:
            centre = rng.uniform(0.15, 0.9) * target + rng.normal(scale=80.0, size=3)
        else:
            centre = nodes[int(rng.integers(0, n))] + rng.normal(scale=350.0, size=3)
        kind = str(rng.choice(["sphere", "capsule", "box"]))
        got = _largest_clear(
            _shape(rng, kind, centre, rng.uniform(80.0, 300.0)), centre, segs, need
        )
        if got is not None and got[1] * 300.0 >= 40.0:
            obstacles.append(got[0])
    return _case("c", f"{len(obstacles)} obst/{pattern}", g, n, planner, obstacles, target, act)


def unreachable(rng) -> HardCase:
    """Family d: a target with no valid plan (far, inside a solid, or caged)."""
    g = _base()
    n = int(rng.integers(3, 9))
    planner = _planner(rng)
    kind = str(rng.choice(["far", "inside", "caged"]))
    if kind == "far":
        d = rng.normal(size=3)
        d[0] = abs(d[0]) + 1.5
        d /= np.linalg.norm(d)
        target = rng.uniform(1.05, 1.4) * n * MAX_CHORD * d
        lo, hi = g.actuator_min, g.actuator_max
        act = rng.uniform(lo, hi, (n, 3))
        obstacles = []
        centre = 0.5 * chain_fk(g, act).tip + rng.normal(scale=80.0, size=3)
        obstacles.append(vgt.Sphere(centre, rng.uniform(80.0, 250.0)))
        return _case("d", kind, g, n, planner, obstacles, target, None)
    act, _ = bent_witness(rng, n)
    target = chain_fk(g, act).tip
    need = planner.clearance + planner.member_radius
    plate = 275.0  # end-plate circumradius (batten 475 / sqrt 3 = 274.2)
    if kind == "inside":
        r = plate + need + rng.uniform(20.0, 300.0)
        if rng.uniform() < 0.5:
            ob = vgt.Sphere(target + rng.uniform(-10.0, 10.0, 3), r)
        else:
            ob = vgt.Box(target, r * rng.uniform(1.0, 1.5, 3), _random_rotation(rng))
        return _case("d", kind, g, n, planner, [ob], target, None)
    rot = _random_rotation(rng)
    inner = rng.uniform(350.0, 600.0)
    thick = rng.uniform(20.0, 50.0)
    from tests.support.physical_oracle import cage_walls

    walls = cage_walls(target, inner, thick, rot)
    return _case("d", kind, g, n, planner, walls, target, None)


GENERATORS = {"a": narrow_passage, "b": behind_obstacle, "c": crowded, "d": unreachable}


def make_cases(family: str, n: int, seed: int) -> list[HardCase]:
    """``n`` seeded cases of one family (same seed, same scenes)."""
    rng = np.random.default_rng([seed, ord(family)])
    return [GENERATORS[family](rng) for _ in range(n)]


def witness_ok(case: HardCase) -> bool:
    """The hidden witness passes the independent check (the scene is feasible)."""
    from tests.support.physical_oracle import independent_check

    chk = independent_check(case.scene, case.target, case.witness)
    return chk.passes(case.scene)


@dataclass
class FamilyRun:
    family: str
    count: int
    statuses: collections.Counter
    times_ms: list
    oracle_pass: int
    n_success: int
    start_collides: int
    failures: list

    @property
    def rate(self) -> float:
        """Success rate; for the unreachable family the share correctly refused."""
        if self.family == "d":
            good = self.statuses["unreachable"] + self.statuses["infeasible"]
            return good / self.count
        return self.statuses["converged"] / self.count


def run_family(family: str, n: int, seed: int, verbose: bool = False) -> FamilyRun:
    """Plan every case of a family with ``vgt.plan`` and check the successes."""
    from tests.support.physical_oracle import independent_check

    cases = make_cases(family, n, seed)
    statuses: collections.Counter = collections.Counter()
    times, failures = [], []
    ok = n_success = 0
    for i, c in enumerate(cases):
        t0 = time.perf_counter()
        res = vgt.plan(c.scene, c.target)
        times.append(1e3 * (time.perf_counter() - t0))
        statuses[res.status] += 1
        if res.success:
            n_success += 1
            ok += independent_check(c.scene, c.target, res.actuators).passes(c.scene)
        if res.success == (family == "d"):
            failures.append((i, c.kind, res.status, res.message[:160]))
        if verbose:
            print(f"  {family}{i:03d} {c.kind:18s} {res.status:16s} {times[-1]:8.0f} ms")
    collide = sum(c.start_collides for c in cases)
    return FamilyRun(family, n, statuses, times, ok, n_success, collide, failures)


def table(runs: list[FamilyRun]) -> str:
    """The report table."""
    head = (
        f"{'family':18s} {'n':>4s} {'success':>8s} {'median ms':>10s} {'p90 ms':>8s} "
        f"{'oracle ok':>10s} {'start hits':>10s}  statuses"
    )
    lines = [head, "-" * len(head)]
    for r in runs:
        t = np.asarray(r.times_ms)
        lines.append(
            f"{FAMILIES[r.family]:18s} {r.count:4d} {r.rate:8.1%} {np.median(t):10.0f} "
            f"{np.percentile(t, 90):8.0f} {f'{r.oracle_pass}/{r.n_success}':>10s} "
            f"{r.start_collides:10d}  {dict(sorted(r.statuses.items()))}"
        )
    lines.append(
        "success: share converged (d: share answered unreachable/infeasible); oracle ok: "
        "successes passing the independent truss-oracle check; start hits: scenes whose "
        "start configuration collides"
    )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20, help="scenes per family (default 20)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--families", default="abcd")
    ap.add_argument("--verbose", action="store_true", help="one line per plan")
    ap.add_argument("--check-witness", action="store_true", help="oracle-check every witness")
    args = ap.parse_args(argv)
    fams = [f for f in args.families.replace(",", "") if f in FAMILIES]
    if args.check_witness:
        for f in fams:
            if f != "d":
                bad = [
                    i for i, c in enumerate(make_cases(f, args.n, args.seed)) if not witness_ok(c)
                ]
                print(f"family {f}: witnesses failing the oracle: {bad}")
    runs = []
    for f in fams:
        runs.append(run_family(f, args.n, args.seed, args.verbose))
        for fail in runs[-1].failures:
            print(f"  {FAMILIES[f]} failure {fail}")
    print(table(runs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
