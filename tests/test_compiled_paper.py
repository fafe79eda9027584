"""The kernels of the paper path (vgt.kernels.paper, Cython) against independent references.

References: PaperProblem.kkt_components (dense Jacobian) and the vectorised
numpy certificate, closed forms and single-contact closed forms (free rods,
pooled rods by Newton with numpy.linalg.solve and eigvalsh) of
tests/support/paper_kernel_oracle.py; the batched chain_ik (vgt.chain) and
stroke_margin. Random, seeded inputs, with the edge cases each kernel
branches on.
"""

import numpy as np
import pytest

from vgt.chain import chain_fk, chain_ik, local_tops
from vgt.errors import UnreachableError
from vgt.kernels.paper import (
    batch_closed_form_certificate,
    best_single_contact,
    chain_ik_stroke,
    closed_form_certificate,
    equal_weight_closed_form,
    kkt_certificate,
    single_contact_candidates,
)
from vgt.module import inverse_angles, stroke_margin
from vgt.planning import PaperProblem
from vgt.planning.api import _actuators_and_worst_margin
from vgt.planning.paper.fast import _certified
from vgt.planning.result import FEASIBILITY_TOL

from tests.support.paper_kernel_oracle import (
    batch_closed_form,
    certificate,
    equal_weight_chains,
    single_contact_points,
)

PARTS = ("stationarity", "complementarity", "dual_infeasibility", "primal_infeasibility")


def random_problem(rng, n, nb, weights=None):
    spheres = [(rng.normal(scale=900, size=3), rng.uniform(50, 400)) for _ in range(nb)]
    k = rng.uniform(0.001, 0.1) if weights is None else weights
    return PaperProblem(rng.uniform(500, 3000, 3), n, 740, 850, k, spheres)


def kernel_parts(p, x, lam):
    out = kkt_certificate(
        x, lam, p.target, p.weights, p.rod_min, p.rod_max, p.sphere_centers, p.sphere_radii
    )
    return dict(zip(PARTS, out[:4], strict=True)), out[4]


def assert_parts_equal(p, x, lam, ours, theirs, f_ours, f_theirs):
    """Equal to 1e-12 of the parts' own size or of the size of their terms.

    The parts are maxima of sums that cancel (at a KKT point they are rounding
    noise), so their absolute error scales with the terms: ``(1 + |lam|) L^2``
    in length unit squared, ``L`` the largest coordinate or rod bound.
    """
    L = max(p.rod_max, np.abs(x).max(), np.abs(p.target).max())
    terms = (1.0 + np.abs(lam).max() + p.weights.max()) * L * L
    for key in PARTS:
        scale = terms / L if key == "stationarity" else terms
        if key == "dual_infeasibility":
            scale = 0.0  # no arithmetic: -min(lam) exactly
        assert ours[key] == pytest.approx(theirs[key], rel=1e-12, abs=1e-12 * scale), key
    assert f_ours == pytest.approx(f_theirs, rel=1e-12)


def test_certificate_kernel_equals_numpy_and_dense_references():
    rng = np.random.default_rng(11)
    for trial in range(300):
        n, nb = int(rng.integers(1, 13)), int(rng.integers(0, 4))
        weights = rng.uniform(0.001, 0.1, n) if trial % 3 == 0 else None
        p = random_problem(rng, n, nb, weights)
        x = rng.normal(scale=800.0, size=(n, 3))
        lam = rng.uniform(-0.1, 1.0, p.m)
        if trial % 5 == 0:  # edge cases: zero multipliers, a node on a sphere, a zero rod
            lam[rng.random(p.m) < 0.5] = 0.0
            if nb:
                u = rng.normal(size=3)
                x[-1] = p.sphere_centers[0] + p.sphere_radii[0] * u / np.linalg.norm(u)
            if n > 1:
                x[1] = x[0]
        ours, f = kernel_parts(p, x, lam)
        theirs, f_ref = certificate(p, x.copy(), lam)
        assert_parts_equal(p, x, lam, ours, theirs, f, f_ref)
        dense = p.kkt_components(x.ravel(), lam)
        for key in PARTS:
            assert ours[key] == pytest.approx(dense[key], rel=1e-9, abs=1e-6), key
        assert f == pytest.approx(p.objective(x.ravel()), rel=1e-12)


def random_target(rng, n, rod_min=740.0, rod_max=850.0):
    """Targets across every branch: folded, clipped at rod_min, free, clipped at rod_max."""
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    if rng.random() < 0.1:
        u = np.array([0.0, 0.0, rng.choice([-1.0, 1.0])])  # fold basis: the other helper
    scale = rng.choice([rng.uniform(0.05, 1.0) * n * rod_min, rng.uniform(0.9, 1.2) * n * rod_max])
    return u * scale


def test_closed_form_kernel_equals_equal_weight_chains():
    rng = np.random.default_rng(12)
    for trial in range(400):
        n, nb = int(rng.integers(1, 13)), int(rng.integers(0, 3))
        k0 = rng.uniform(0.001, 0.2)
        m = n + 1 + n * nb
        target = random_target(rng, n) if trial % 50 else np.zeros(3)
        applies, x_ref, lam_ref = equal_weight_chains(target[None], n, 740.0, 850.0, k0, m)
        x, lam = np.full((n, 3), np.nan), np.full(m, np.nan)
        ok = equal_weight_closed_form(target, np.full(n, k0), 740.0, 850.0, x, lam)
        assert ok == applies[0]
        if ok:
            np.testing.assert_allclose(x, x_ref[0], rtol=1e-12, atol=1e-12 * 850 * n)
            np.testing.assert_allclose(lam, lam_ref[0], rtol=1e-12, atol=1e-12 * k0 * n)


def test_closed_form_kernel_refuses_unequal_or_zero_weights():
    x, lam = np.zeros((3, 3)), np.zeros(4)
    target = np.array([2400.0, 10.0, 0.0])
    assert not equal_weight_closed_form(target, np.array([0.01, 0.02, 0.01]), 740.0, 850.0, x, lam)
    assert not equal_weight_closed_form(target, np.zeros(3), 740.0, 850.0, x, lam)
    assert not x.any() and not lam.any()


def test_closed_form_certificate_is_the_closed_form_and_its_certificate():
    rng = np.random.default_rng(13)
    for _ in range(200):
        n, nb = int(rng.integers(1, 9)), int(rng.integers(0, 3))
        p = random_problem(rng, n, nb, weights=rng.uniform(0.001, 0.1))
        p.target = random_target(rng, n)
        x, lam = np.empty((n, 3)), np.empty(p.m)
        applies, *parts, f = closed_form_certificate(
            p.target, p.weights, p.rod_min, p.rod_max, p.sphere_centers, p.sphere_radii, x, lam
        )
        assert applies
        theirs, f_ref = certificate(p, x.copy(), lam)
        assert_parts_equal(p, x, lam, dict(zip(PARTS, parts, strict=True)), theirs, f, f_ref)


def test_batch_closed_form_kernel_equals_the_vectorised_numpy_pass():
    rng = np.random.default_rng(14)
    for _ in range(30):
        n, nb, K = int(rng.integers(1, 9)), int(rng.integers(0, 3)), int(rng.integers(1, 60))
        p = random_problem(rng, n, nb, weights=rng.uniform(0.001, 0.1))
        targets = np.array([random_target(rng, n) for _ in range(K)])
        targets[0] = 0.0  # a target at the base: no closed form
        kkt_tol = 1e-9
        ref_ok, x_ref, lam_ref, parts, f_ref = batch_closed_form(
            targets, n, 740.0, 850.0, p.weights[0], p.sphere_centers, p.sphere_radii, kkt_tol
        )
        x, lam, values = np.empty((K, n, 3)), np.empty((K, p.m)), np.empty((3, K))
        ok = np.full(K, 7, dtype=np.uint8)
        count = batch_closed_form_certificate(
            targets,
            p.weights,
            740.0,
            850.0,
            p.sphere_centers,
            p.sphere_radii,
            kkt_tol,
            FEASIBILITY_TOL,
            x,
            lam,
            *values,
            ok,
        )
        np.testing.assert_array_equal(ok, ref_ok.astype(np.uint8))
        assert count == ref_ok.sum()
        ok = ok.astype(bool)
        kkt = np.maximum.reduce([parts[key] for key in PARTS])
        np.testing.assert_allclose(x[ok], x_ref[ok], rtol=1e-12, atol=1e-12 * 850 * n)
        np.testing.assert_allclose(lam[ok], lam_ref[ok], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(values[0, ok], f_ref[ok], rtol=1e-12)
        # rounding noise of sums that cancel: 1e-12 of their terms (see assert_parts_equal)
        terms = (1.0 + np.abs(lam_ref).max() + p.weights[0]) * (850.0 * n) ** 2
        np.testing.assert_allclose(values[1, ok], kkt[ok], rtol=1e-12, atol=1e-12 * terms)
        viol = parts["primal_infeasibility"][ok]
        np.testing.assert_allclose(values[2, ok], viol, rtol=1e-12, atol=1e-12 * terms)


def kernel_ik(geom, nodes):
    act = np.full((len(nodes), 3), np.nan)
    out = chain_ik_stroke(
        geom.packed,
        nodes,
        geom.actuator_min,
        geom.actuator_max,
        act,
    )
    return act, out


def test_ik_stroke_kernel_equals_batched_chain_ik_and_stroke_margin(geom):
    rng = np.random.default_rng(15)
    lo, hi = geom.actuator_min, geom.actuator_max
    for _ in range(300):
        n = int(rng.integers(1, 16))
        # inside and outside the stroke (the forward kinematics assembles both)
        act = rng.uniform(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo), (n, 3))
        nodes = chain_fk(geom, act).nodes
        ref = chain_ik(geom, nodes[None])[0]  # batched: the numpy path
        ours, (code, _, _, _, _, worst, i, k) = kernel_ik(geom, nodes)
        assert code == 0
        np.testing.assert_allclose(ours, ref, rtol=1e-12)
        margin = stroke_margin(geom, ref)
        assert worst == pytest.approx(margin.min(), rel=1e-12, abs=1e-9)
        assert margin[i, k] == pytest.approx(margin.min(), abs=1e-9)


def test_ik_stroke_kernel_names_the_first_unreachable_module(geom):
    rng = np.random.default_rng(16)
    for _ in range(200):
        n = int(rng.integers(1, 12))
        nodes = chain_fk(geom, rng.uniform(500, 650, (n, 3))).nodes.copy()
        j = int(rng.integers(0, n))
        prev = nodes[j - 1] if j else np.zeros(3)
        nodes[j:] += rng.normal(scale=rng.choice([100.0, 600.0]), size=3)  # break module j
        if rng.random() < 0.3:
            nodes[j:] += 2 * (prev - nodes[j])  # behind its base
        tops = local_tops(nodes[None])[0]
        _, codes = inverse_angles(geom, tops)
        _, (code, module, tx, ty, tz, *_) = kernel_ik(geom, nodes)
        bad = np.flatnonzero(codes)
        if not bad.size:
            assert code == 0
            continue
        assert (code, module) == (codes[bad[0]], bad[0])
        np.testing.assert_allclose([tx, ty, tz], tops[module], rtol=1e-12, atol=1e-9)
        with pytest.raises(UnreachableError) as err:
            _actuators_and_worst_margin(geom, nodes)
        assert err.value.module == module


def random_contact_problem(rng, n):
    """Straight optima blocked by one or two spheres near a node (free and pooled contacts)."""
    direction = np.array([1.0, *rng.uniform(-0.08, 0.08, 2)])
    target = rng.uniform(760, 840) * (n + 0.01) * direction / np.linalg.norm(direction)
    straight = PaperProblem(target, n, 740, 850, 0.01).closed_form_optimum().reshape(n, 3)
    spheres = []
    for _ in range(int(rng.integers(1, 3))):
        offset = rng.normal(size=3)
        offset -= (offset @ direction) * direction / (direction @ direction)
        center = straight[int(rng.integers(0, n))] + rng.uniform(0, 150) * offset / np.linalg.norm(
            offset
        )
        spheres.append((center, rng.uniform(100, 300)))
    return PaperProblem(target, n, 740, 850, rng.choice([0.01, 0.05]), spheres)


def test_contact_candidate_kernel_equals_single_contact_points():
    rng = np.random.default_rng(17)
    seen = 0
    for _ in range(300):
        p = random_contact_problem(rng, int(rng.integers(1, 10)))
        ref = single_contact_points(p)
        xs, lams = np.empty((p.n_spheres * p.n, p.n, 3)), np.empty((p.n_spheres * p.n, p.m))
        count = single_contact_candidates(
            p.target, p.weights, p.rod_min, p.rod_max, p.sphere_centers, p.sphere_radii, xs, lams
        )
        assert count == len(ref)
        seen += count
        for q, (X, lam) in enumerate(ref):
            np.testing.assert_allclose(xs[q].ravel(), X, rtol=1e-12, atol=1e-12 * 850 * p.n)
            np.testing.assert_allclose(lams[q], lam, rtol=1e-9, atol=1e-12)
    assert seen > 200


def test_best_contact_kernel_picks_the_certified_least_objective_candidate():
    rng = np.random.default_rng(18)
    found_any = 0
    for _ in range(200):
        p = random_contact_problem(rng, int(rng.integers(1, 10)))
        ref = None
        for X, lam in single_contact_points(p):  # numpy candidates, numpy certificate
            parts, f = certificate(p, X.reshape(p.n, 3), lam)
            if _certified(p, parts, 1e-9) and (ref is None or f < ref[2]):
                ref = (X, lam, f)
        x, lam = np.empty((p.n, 3)), np.empty(p.m)
        found, *_, f = best_single_contact(
            p.target,
            p.weights,
            p.rod_min,
            p.rod_max,
            p.sphere_centers,
            p.sphere_radii,
            1e-9,
            FEASIBILITY_TOL,
            x,
            lam,
        )
        assert found == (ref is not None)
        if found:
            found_any += 1
            np.testing.assert_allclose(x.ravel(), ref[0], rtol=1e-12, atol=1e-12 * 850 * p.n)
            assert f == pytest.approx(ref[2], rel=1e-12)
    assert found_any > 100


def numpy_best_contact(p):
    best = None
    with np.errstate(all="ignore"):
        for X, lam in single_contact_points(p):
            parts, f = certificate(p, X.reshape(p.n, 3), lam)
            if _certified(p, parts, 1e-9) and (best is None or f < best[1]):
                best = (X, f)
    return best


@pytest.mark.parametrize("case", ["base in sphere", "target on sphere", "sphere at target"])
def test_contact_kernel_on_degenerate_geometry_matches_numpy(case):
    """Where numpy divides by zero (and rejects the candidate) the kernel returns no candidate."""
    rng = np.random.default_rng(20)
    for _ in range(40):
        n, R = int(rng.integers(1, 6)), rng.uniform(100, 900)
        target = rng.normal(size=3) * rng.choice([300.0, 2400.0])
        center = {
            "base in sphere": np.array([R, 0.0, 0.0]),
            "target on sphere": target + R * np.array([1.0, 0.0, 0.0]),
            "sphere at target": target,
        }[case]
        p = PaperProblem(target, n, 740, 850, 0.01, [(center, R)])
        ref = numpy_best_contact(p)
        x, lam = np.empty((n, 3)), np.empty(p.m)
        found, *_ = best_single_contact(
            p.target, p.weights, 740.0, 850.0, p.sphere_centers, p.sphere_radii, 1e-9, 1e-6, x, lam
        )
        assert found == (ref is not None)
        if found:
            np.testing.assert_allclose(x.ravel(), ref[0], rtol=1e-12, atol=1e-9)


def test_ik_kernel_on_zero_length_modules_matches_numpy(geom):
    nodes = chain_fk(geom, np.full((4, 3), 560.0)).nodes.copy()
    for j in range(4):
        bad = nodes.copy()
        bad[j] = bad[j - 1] if j else 0.0  # module j has zero length
        _, codes = inverse_angles(geom, local_tops(bad[None])[0])
        _, (code, module, *_) = kernel_ik(geom, bad)
        first = int(np.flatnonzero(codes)[0])
        assert (code, module) == (codes[first], first)


def test_kernels_refuse_mismatched_shapes(geom):
    p = PaperProblem((2400.0, 0.0, 0.0), 3, 740, 850, 0.01, [((1500.0, 0.0, 0.0), 100.0)])
    args = (p.target, p.weights, p.rod_min, p.rod_max, p.sphere_centers, p.sphere_radii)
    with pytest.raises(ValueError, match="lam"):
        kkt_certificate(np.zeros((3, 3)), np.zeros(p.m - 1), *args)
    with pytest.raises(ValueError, match="x"):
        closed_form_certificate(*args, np.zeros((2, 3)), np.zeros(p.m))
    with pytest.raises(ValueError, match="ok"):
        batch_closed_form_certificate(
            np.ones((2, 3)),
            *args[1:],
            1e-9,
            1e-6,
            np.zeros((2, 3, 3)),
            np.zeros((2, p.m)),
            np.zeros(2),
            np.zeros(2),
            np.zeros(2),
            np.zeros(3, dtype=np.uint8),
        )
    with pytest.raises(ValueError, match="p"):
        chain_ik_stroke(np.zeros(5), np.ones((2, 3)), 0.0, 1.0, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="act"):
        chain_ik_stroke(geom.packed, np.ones((2, 3)), 0.0, 1.0, np.zeros((3, 3)))
