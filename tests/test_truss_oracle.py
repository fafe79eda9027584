"""The truss oracle itself, checked against reference values and its own equations."""

from __future__ import annotations

import numpy as np
import pytest

from tests.support.truss_oracle import local_vertices, solve_truss_chain

L0 = L = 475.0
S = 82.0
REL = 1e-10


@pytest.mark.parametrize(
    ("actuators", "expected"),
    [
        ((475.0, 475.0, 475.0), (857.6718, 0.0, 0.0)),
        ((500.0, 560.0, 620.0), (804.9190, -5.2549, 102.5016)),
    ],
)
def test_single_module_top_centre_matches_model_check_values(actuators, expected):
    sol = solve_truss_chain(L0, L, S, [actuators])
    np.testing.assert_allclose(sol.nodes[0], expected, atol=1e-4)
    assert sol.residual <= REL * L0


@pytest.mark.parametrize(("actuator", "rod"), [(493.02, 850.0), (665.21, 740.0)])
def test_equal_actuators_give_the_model_rod_lengths(actuator, rod):
    sol = solve_truss_chain(L0, L, S, [(actuator,) * 3])
    assert abs(np.linalg.norm(sol.nodes[0]) - rod) <= 0.05
    # equal actuators: a straight rod along the bottom normal, frame unchanged
    np.testing.assert_allclose(sol.nodes[0][1:], 0.0, atol=1e-9)
    np.testing.assert_allclose(sol.rotations[0], np.eye(3), atol=1e-12)


def test_longer_actuators_shorten_the_module():
    rods = [
        np.linalg.norm(solve_truss_chain(L0, L, S, [(a,) * 3]).nodes[0])
        for a in np.linspace(480.0, 660.0, 7)
    ]
    assert np.all(np.diff(rods) < 0)


def _random_chains(seed, count=12):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = int(rng.integers(1, 11))
        yield rng.uniform(500.0, 650.0, size=(n, 3))


@pytest.mark.parametrize("seed", [2345, 7, 99])
def test_random_chains_meet_every_member_length(seed):
    for acts in _random_chains(seed):
        sol = solve_truss_chain(L0, L, S, acts)
        n = len(acts)
        assert sol.residual <= REL * L0
        errors = sol.member_length_errors()
        assert errors.shape == (21 * n + 3,)
        assert np.max(errors) <= REL * L0
        # independent recount of the 18 unknown-fixing lengths of each module
        for m in range(n):
            V, G, Gp, T = sol.bottom[m], sol.middle[m], sol.middle_top[m], sol.top[m]
            for i in range(3):
                for a in range(3):
                    if a != i:
                        assert abs(np.linalg.norm(G[i] - V[a]) - L) <= REL * L
                        assert abs(np.linalg.norm(T[a] - Gp[i]) - L) <= REL * L
            for k, (i, j) in enumerate([(0, 1), (1, 2), (2, 0)]):
                assert abs(np.linalg.norm(G[j] - G[i]) - acts[m, k]) <= REL * L
                assert abs(np.linalg.norm(T[j] - T[i]) - L0) <= REL * L
            np.testing.assert_allclose(np.linalg.norm(Gp - G, axis=1), S, rtol=1e-12)


@pytest.mark.parametrize("seed", [11, 12])
def test_top_triangle_is_the_bottom_triangle_in_the_top_frame(seed):
    Vloc = local_vertices(L0)
    for acts in _random_chains(seed, count=6):
        sol = solve_truss_chain(L0, L, S, acts)
        for m in range(len(acts)):
            R = sol.rotations[m]
            np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
            assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
            # congruent, same labels and orientation: exact fit, not just a best fit
            np.testing.assert_allclose(sol.nodes[m] + Vloc @ R.T, sol.top[m], atol=1e-9 * L0)
            if m > 0:
                np.testing.assert_array_equal(sol.bottom[m], sol.top[m - 1])
            # the top frame's x axis points onwards, away from the module's bottom
            assert (sol.nodes[m] - sol.bottom[m].mean(axis=0)) @ R[:, 0] > 0


def test_members_are_labelled_and_counted():
    sol = solve_truss_chain(L0, L, S, [(500.0, 560.0, 620.0), (600.0, 520.0, 640.0)])
    mem = sol.members()
    assert mem.segments.shape == (21 * 2 + 3, 2, 3)
    counts = {k: mem.kinds.count(k) for k in set(mem.kinds)}
    assert counts == {
        "bottom_batten": 3,
        "bottom_longeron": 12,
        "actuator": 6,
        "offset": 6,
        "top_longeron": 12,
        "top_batten": 6,
    }
    assert np.array_equal(np.bincount(mem.modules), [24, 21])


def test_other_geometry_converges():
    rng = np.random.default_rng(5)
    sol = solve_truss_chain(300.0, 350.0, 20.0, rng.uniform(280.0, 420.0, size=(8, 3)))
    assert np.max(sol.member_length_errors()) <= REL * 350.0
