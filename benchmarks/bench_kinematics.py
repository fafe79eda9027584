"""Per-call and batch timings of one module's and a chain's kinematics, and the start-up time.

Run: ``python -m benchmarks.bench_kinematics``. Prints a table; the peer for
``forward`` is scipy's generic root finder on the same closure equations, and
the peer for ``forward_all(..., physical_only=False)`` (every real assembly
mode) is scipy's ``root`` from a 6 x 6 x 6 grid of starts over the torus of
face angles, with the number of distinct modes each finds. The start-up row
is the wall time of a fresh ``python -c "import vgt; vgt.fk(...)"`` (best of
5). To compare two versions of the package, run it with each on
``PYTHONPATH`` (e.g. ``PYTHONPATH=/path/to/other/src``), alternately.
"""

from __future__ import annotations

import subprocess
import sys
import time
import timeit

import numpy as np
from scipy.optimize import fsolve, root

import vgt
from vgt import module as mod


def best_time(fn, number: int, repeat: int = 5) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def multistart_modes(geom, lengths, k: int = 6) -> int:
    """Distinct real solutions of the closure equations found by scipy from a k^3 grid."""
    grid = np.linspace(-np.pi + 0.1, np.pi - 0.1, k)
    starts = np.stack(np.meshgrid(grid, grid, grid), -1).reshape(-1, 3)
    scale = 4 * geom.longeron**2
    found: list[np.ndarray] = []
    for s in starts:
        th = root(lambda t: mod.closure(geom, t, lengths) / scale, s, tol=1e-13).x
        th = np.angle(np.exp(1j * th))
        if np.abs(mod.closure(geom, th, lengths)).max() / scale > 1e-10:
            continue
        if not any(np.abs(np.angle(np.exp(1j * (th - f)))).max() < 1e-6 for f in found):
            found.append(th)
    return len(found)


def modes_rows(geom) -> None:
    """Timing of every real assembly mode against the multistart peer."""
    lengths = np.array([560.0, 600.0, 620.0])
    ours = best_time(lambda: mod.forward_all(geom, lengths, physical_only=False), 20)
    physical = best_time(lambda: mod.forward_all(geom, lengths), 20)
    peer = best_time(lambda: multistart_modes(geom, lengths), 1, repeat=2)
    n_ours = len(mod.forward_all(geom, lengths, physical_only=False).angles)
    print(f"\nevery real assembly mode at {tuple(lengths.tolist())}:")
    print(f"{'forward_all, physical modes only':40s} {physical * 1e6:12.1f} us")
    print(f"{'forward_all, every real mode':40s} {ours * 1e6:12.1f} us   {n_ours} modes")
    print(
        f"{'scipy root, 216 starts (peer)':40s} {peer * 1e6:12.1f} us   "
        f"{multistart_modes(geom, lengths)} modes   ({peer / ours:.0f}x slower)"
    )


STARTUP = "import vgt; vgt.fk(vgt.paper_example(), [[550.0] * 3] * 3)"


def startup_time(repeat: int = 5) -> float:
    """Best wall time (s) of a fresh interpreter importing vgt and running one chain fk."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", STARTUP], check=True)
        best = min(best, time.perf_counter() - t0)
    return best


def chain_rows(geom, rng) -> list[tuple[str, float, int]]:
    """Chain fk / ik / Jacobian of 3 modules, one call and a batch of 10,000 chains."""
    from vgt.chain import chain_fk, chain_ik, chain_jacobian

    act = rng.uniform(geom.actuator_min, geom.actuator_max, (10_000, 3, 3))
    nodes = chain_fk(geom, act).nodes
    one_act, one_nodes = act[0], nodes[0]
    return [
        ("chain fk, 3 modules, one call", best_time(lambda: chain_fk(geom, one_act), 500), 1),
        ("chain ik, 3 modules, one call", best_time(lambda: chain_ik(geom, one_nodes), 500), 1),
        (
            "chain Jacobian, 3 modules, one call",
            best_time(lambda: chain_jacobian(geom, one_act), 500),
            1,
        ),
        ("chain fk, batch of 10,000 x 3", best_time(lambda: chain_fk(geom, act), 3), 10_000),
        ("chain ik, batch of 10,000 x 3", best_time(lambda: chain_ik(geom, nodes), 3), 10_000),
    ]


def main() -> None:
    geom = vgt.paper_example().module
    rng = np.random.default_rng(7)
    batch = 100_000
    lengths = rng.uniform(geom.actuator_min, geom.actuator_max, (batch, 3))
    tops = mod.forward(geom, lengths).top
    one_len, one_top = lengths[0], tops[0]

    def scipy_forward():
        fsolve(lambda th: mod.closure(geom, th, one_len), np.full(3, 1.9106), full_output=True)

    rows = [
        ("inverse, one call", best_time(lambda: mod.inverse(geom, one_top), 2000), 1),
        ("forward, one call", best_time(lambda: mod.forward(geom, one_len), 500), 1),
        ("forward, scipy fsolve peer, one call", best_time(scipy_forward, 200), 1),
        ("inverse, batch of 100,000", best_time(lambda: mod.inverse(geom, tops), 3), batch),
        ("forward, batch of 100,000", best_time(lambda: mod.forward(geom, lengths), 3), batch),
        *chain_rows(geom, rng),
    ]
    print(f"{'case':40s} {'time per call':>15s} {'modules/s':>14s}")
    for name, t, count in rows:
        print(f"{name:40s} {t * 1e6:12.1f} us {count / t:14,.0f}")
    ratio = rows[2][1] / rows[1][1]
    print(f"\nforward one call vs scipy fsolve: {ratio:.1f}x faster")
    print(f"start-up, {STARTUP!r}: {startup_time():.3f} s")
    modes_rows(geom)


if __name__ == "__main__":
    main()
