"""The compiled chain model against the numpy one, term by term, on random configurations.

The numpy :class:`ChainModel` (tests/support/chain_model_oracle.py) is itself
tested against finite differences and the independent truss Jacobians
(``test_physical_structured.py``); here every quantity the structured SQP reads
from the compiled model must equal it (its curvature terms one kernel call each:
``SteppedChainModel``, tests/support/stepwise_sqp.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from vgt.distance import sphere_point, sphere_segment
from vgt.errors import InputError
from vgt.obstacles import Sphere
from vgt.planning.physical.compiled_model import CompiledChainModel, chain_model
from vgt.scene import Scene

from tests.support.chain_model_oracle import ChainModel, chord_terms
from tests.support.physical_oracle import random_case
from tests.support.stepwise_sqp import SteppedChainModel

POINT_FIELDS = (
    "nodes",
    "tip",
    "normal",
    "chords",
    "angles",
    "parent",
    "clearance",
    "tip_jacobian",
    "normal_jacobian",
    "omega",
    "clearance_jacobian",
    "chord_jacobian",
    "local_omega",
    "points",
    "pair_ga",
    "pair_gb",
)


def _pair(seed: int, n: int):
    rng = np.random.default_rng(seed)
    case = random_case(rng, n_modules=n, kinds=("sphere", "capsule", "box"))
    g = case.scene.module
    x0 = rng.uniform(g.actuator_min + 5, g.actuator_max - 5, 3 * n)
    x = np.clip(x0 + rng.normal(scale=10.0, size=3 * n), g.actuator_min, g.actuator_max)
    fast, ref = SteppedChainModel(case.scene), ChainModel(case.scene)
    for model in (fast, ref):  # a previous point: the compiled model's Newton warm start
        model.evaluate(x0, 0.0, 1e12)
    return case, fast, ref, x, rng


def _close(a, b, scale=1.0):
    return np.abs(np.asarray(a) - np.asarray(b)).max(initial=0.0) <= 1e-9 * max(scale, 1.0)


@pytest.mark.parametrize("seed,n", [(1, 1), (2, 3), (3, 5), (4, 8), (5, 20)])
def test_every_point_field_matches_the_numpy_model(seed, n):
    _, fast, ref, x, _ = _pair(seed, n)
    for within in (1e12, 50.0, 0.0):
        pf, pr = fast.evaluate(x, 0.0, within), ref.evaluate(x, 0.0, within)
        assert np.array_equal(pf.pairs, pr.pairs)
        for name in POINT_FIELDS:
            a, b = getattr(pf, name), getattr(pr, name)
            assert _close(a, b, np.abs(b).max(initial=1.0)), name


@pytest.mark.parametrize("seed,n", [(6, 2), (7, 5), (8, 12)])
def test_second_derivatives_and_curvature_terms_match(seed, n):
    _, fast, ref, x, rng = _pair(seed, n)
    pf, pr = fast.evaluate(x, 0.0, 1e12), ref.evaluate(x, 0.0, 1e12)
    sf, sr = fast.local_second(pf), ref.local_second(pr)
    for a, b in zip(sf, sr, strict=True):
        assert np.abs(a - b).max() <= 1e-6 * np.abs(b).max()
    w = np.zeros(len(pf.pairs))
    pick = rng.choice(len(pf.pairs), min(8, len(pf.pairs)), replace=False)
    w[pick] = rng.normal(size=pick.size)
    ef, wf = fast.clearance_terms(pf, w)
    er, wr = ref.clearance_terms(pr, w)
    assert np.abs(wf - wr).max() <= 1e-6 * np.abs(wr).max()
    mu, mun = rng.normal(size=3), rng.normal(size=3)
    hf = fast.weighted_hessian(pf, mu, mun, sf, ef)
    hr = ref.weighted_hessian(pr, mu, mun, sr, er)
    assert np.abs(hf - hr).max() <= 1e-6 * np.abs(hr).max()
    k = np.linspace(0.5, 2.0, n)
    for a, b in zip(chord_terms(pf, k, sf), chord_terms(pr, k, sr), strict=True):
        assert np.abs(np.asarray(a) - np.asarray(b)).max() <= 1e-6 * max(1.0, np.abs(b).max())


@pytest.mark.parametrize("seed,n", [(6, 2), (7, 5), (8, 12)])
def test_fused_lagrangian_curvature_is_the_sum_of_its_parts(seed, n):
    _, fast, ref, x, rng = _pair(seed, n)
    pf, pr = fast.evaluate(x, 0.0, 1e12), ref.evaluate(x, 0.0, 1e12)
    sf, sr = fast.local_second(pf), ref.local_second(pr)
    zero = np.zeros(3)
    for trial in range(6):
        w = np.zeros(len(pf.pairs))
        if trial % 3:  # some pairs weighted (one tiny: below the selection's cutoff)
            pick = rng.choice(len(pf.pairs), min(8, len(pf.pairs)), replace=False)
            w[pick] = rng.normal(size=pick.size)
            w[pick[0]] *= 1e-12
        mu = rng.normal(size=3) if trial % 2 else zero
        mun = rng.normal(size=3) if trial > 2 else zero
        got = fast.lagrangian_curvature(pf, mu, mun, sf, w)
        ef, wf = fast.clearance_terms(pf, w)
        parts = fast.weighted_hessian(pf, mu, mun, sf, ef) + wf
        er, wr = ref.clearance_terms(pr, w)
        numpy_ref = ref.weighted_hessian(pr, mu, mun, sr, er) + wr
        scale = max(1e-300, np.abs(numpy_ref).max())
        assert np.abs(got - parts).max() <= 1e-12 * max(scale, np.abs(parts).max())
        assert np.abs(got - numpy_ref).max() <= 1e-6 * scale
        assert np.any(got) == (np.any(w) or np.any(mu) or np.any(mun))


def test_a_configuration_newton_cannot_reach_is_left_to_the_numpy_path():
    case, fast, ref, _, _ = _pair(9, 4)
    g = case.scene.module
    far = np.full(12, g.actuator_max)
    fast._angles = np.full((4, 3), 3.1)  # a start off the assembly branch's basin
    pf, pr = fast.evaluate(far, 0.0, 1e12), ref.evaluate(far, 0.0, 1e12)
    assert np.allclose(pf.tip, pr.tip, atol=1e-9)


class Blob(Sphere):
    """A sphere whose distances are its own functions (the same numbers), which no kernel mirrors.

    The structured planner refuses scenes of it (no compiled distance).
    """

    @staticmethod
    def point_kernel(shape, p):
        return sphere_point(shape, p)

    @staticmethod
    def segment_kernel(shape, a, b):
        return sphere_segment(shape, a, b)


def test_a_shape_without_a_compiled_distance_is_an_input_error_naming_it():
    case, *_ = _pair(10, 3)
    assert isinstance(chain_model(case.scene), CompiledChainModel)

    obstacles = (Sphere([0, 0, -900], 50), Blob([900, 0, 0], 50))
    scene = Scene(case.scene.module, case.scene.n_modules, obstacles=obstacles)
    with pytest.raises(InputError, match=r"scene\.obstacles\[1\].*'Blob'"):
        chain_model(scene)


def test_slsqp_plans_a_shape_through_its_own_kernels_as_the_compiled_one():
    import vgt

    paper = vgt.paper_example()
    centre, target = np.array([800.0, 0.0, 0.0]), np.array([2300.0, 100.0, 100.0])
    plans = []
    for shape in (Blob, Sphere):
        scene = Scene(paper.module, paper.n_modules, obstacles=(shape(centre, 120.0),))
        plans.append(vgt.plan(scene, target, solver="slsqp"))
    with pytest.raises(InputError, match="Blob"):
        vgt.plan(Scene(paper.module, paper.n_modules, obstacles=(Blob(centre, 120.0),)), target)
    assert all(p.success and p.diagnostics["planner"] == "slsqp" for p in plans)
    # the own kernels (numpy) and the compiled distances: the same plan to rounding
    assert np.abs(plans[0].actuators - plans[1].actuators).max() < 1e-7
