"""Seeded random scenes (3-8 modules, 1-5 mixed obstacles across the straight path).

Every scene has a known valid plan (its target is the tip of a hidden witness
configuration that every obstacle clears), so every failure is the planner's:
the one ``vgt.plan(scene, target)`` runs (the structured SQP, with the SLSQP
planner as its fallback).
Every result that says success must pass the independent truss-oracle check;
every failure must say why. The default suite runs 30 scenes; the test marked
``slow`` runs the 200 the issue asks for (about a minute on 2 cores) and
prints the success rate and the time per plan.
"""

from __future__ import annotations

import collections

import numpy as np
import pytest

import vgt
from vgt.planning.result import STATUS_MESSAGES

from tests.support.physical_oracle import independent_check, random_case


def _run(n_scenes: int, seed: int):
    rng = np.random.default_rng(seed)
    statuses = collections.Counter()
    times, failures, oracle_failures = [], [], []
    for i in range(n_scenes):
        case = random_case(rng)
        res = vgt.plan(case.scene, case.target)
        times.append(res.solve_time)
        statuses[res.status] += 1
        assert res.status in STATUS_MESSAGES
        if res.success:
            chk = independent_check(case.scene, case.target, res.actuators)
            if not chk.passes(case.scene):
                oracle_failures.append((i, chk))
        else:
            assert res.message and res.message != STATUS_MESSAGES[res.status]
            failures.append((i, res.status, res.message))
    rate = statuses["converged"] / n_scenes
    ms = 1e3 * np.array(times)
    print(
        f"\n{n_scenes} scenes (seed {seed}): success rate {rate:.1%}, statuses {dict(statuses)}, "
        f"time per plan median {np.median(ms):.0f} ms, mean {ms.mean():.0f} ms, "
        f"max {ms.max():.0f} ms"
    )
    for f in failures:
        print("  failure", f)
    return rate, oracle_failures


def test_random_scenes_every_success_passes_the_oracle():
    rate, oracle_failures = _run(30, seed=11)
    assert not oracle_failures, oracle_failures
    assert rate >= 0.9


@pytest.mark.slow
def test_random_scenes_200():
    # speed is measured in benchmarks/bench_physical_speed.py, not asserted here
    rate, oracle_failures = _run(200, seed=2024)
    assert not oracle_failures, oracle_failures
    assert rate >= 0.95
