"""Harder seeded scenes (benchmarks/bench_hard_scenes.py), a modest count, marked ``slow``.

Narrow passages, a target behind an obstacle the straight arm crosses, 5-8
crowding obstacles (each scene built around a hidden witness the independent
oracle accepts), and targets with no valid plan (far away, inside a solid,
caged). Every success must pass the independent truss-oracle check; an
unreachable target must never be reported a success. The success floors are
below the measured rates (see the benchmark) so that they guard regressions,
not luck.
"""

from __future__ import annotations

import pytest

N = 8
SEED = 3


def _bench():
    from benchmarks import bench_hard_scenes

    return bench_hard_scenes


@pytest.mark.slow
@pytest.mark.parametrize("family", ["a", "b", "c"])
def test_hard_feasible_families(family):
    bench = _bench()
    for case in bench.make_cases(family, N, SEED):
        assert bench.witness_ok(case), case.kind  # the scene has a valid plan
    run = bench.run_family(family, N, SEED)
    print("\n" + bench.table([run]))
    assert run.oracle_pass == run.n_success
    assert run.rate >= 0.75


@pytest.mark.slow
def test_hard_unreachable_never_success():
    bench = _bench()
    run = bench.run_family("d", N, SEED)
    print("\n" + bench.table([run]))
    assert run.n_success == 0
    assert run.statuses["unreachable"] + run.statuses["infeasible"] >= N - 1
