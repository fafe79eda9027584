"""One module: reference values, inverse/forward round trips, assembly modes, Jacobian."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vgt
from vgt import module as mod

from tests.support.truss_oracle import solve_truss_chain


def test_model_check_values(geom):
    # check values of docs/conventions.md (module geometry)
    np.testing.assert_allclose(mod.forward(geom, [475, 475, 475]).top, [857.6718, 0, 0], atol=1e-4)
    assert np.linalg.norm(mod.forward(geom, [493.02] * 3).top) == pytest.approx(850, abs=0.01)
    assert np.linalg.norm(mod.forward(geom, [665.21] * 3).top) == pytest.approx(740, abs=0.01)
    np.testing.assert_allclose(
        mod.forward(geom, [500, 560, 620]).top, [804.9190, -5.2549, 102.5016], atol=1e-4
    )


def test_paper_stroke_maps_exactly_to_rod_limits(geom):
    assert geom.actuator_min == pytest.approx(493.0157, abs=1e-4)
    assert geom.actuator_max == pytest.approx(665.2070, abs=1e-4)
    np.testing.assert_allclose(
        mod.forward(geom, [geom.actuator_min] * 3).top, [850, 0, 0], atol=1e-9
    )
    np.testing.assert_allclose(
        mod.forward(geom, [geom.actuator_max] * 3).top, [740, 0, 0], atol=1e-9
    )


def test_forward_matches_truss_oracle(geom, rng):
    lengths = rng.uniform(geom.actuator_min, geom.actuator_max, (20, 3))
    pose = mod.forward(geom, lengths)
    for lk, top, rot in zip(lengths, pose.top, pose.rotation, strict=True):
        truss = solve_truss_chain(475, 475, 82, lk[None])
        np.testing.assert_allclose(top, truss.nodes[0], atol=1e-8)
        np.testing.assert_allclose(rot, truss.rotations[0], atol=1e-10)


def test_forward_reaches_full_precision(geom, rng):
    lengths = rng.uniform(geom.actuator_min - 50, geom.actuator_max + 50, (1000, 3))
    pose = mod.forward(geom, lengths)
    assert pose.residual.max() <= 1e-12
    # from a given starting solution too
    again = mod.forward(geom, lengths + 1.0, initial=pose.angles)
    assert again.residual.max() <= 1e-12


def test_inverse_forward_round_trip_batch(geom, rng):
    lengths = rng.uniform(geom.actuator_min, geom.actuator_max, (500, 3))
    tops = mod.forward(geom, lengths).top
    np.testing.assert_allclose(mod.inverse(geom, tops), lengths, rtol=0, atol=1e-8)


def test_one_module_and_batch_inverse_agree(geom, rng):
    tops = mod.forward(geom, rng.uniform(500, 650, (30, 3))).top
    batch = mod.inverse(geom, tops)
    one = np.array([mod.inverse(geom, t) for t in tops])
    np.testing.assert_allclose(one, batch, rtol=1e-14, atol=1e-10)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(500.0, 660.0), min_size=3, max_size=3))
def test_ik_of_fk_is_identity(lengths):
    geom = vgt.paper_example().module
    top = mod.forward(geom, lengths).top
    np.testing.assert_allclose(mod.inverse(geom, top), lengths, atol=1e-8)


def test_inverse_rejects_point_behind_base(geom):
    with pytest.raises(vgt.UnreachableError, match="behind the base") as info:
        mod.inverse(geom, [-10.0, 5.0, 0.0])
    assert info.value.module == 0


def test_inverse_names_side_without_root(geom):
    with pytest.raises(vgt.UnreachableError, match=r"side .* has no real root"):
        mod.inverse(geom, [3000.0, 0.0, 0.0])
    # a batch names the offending point
    with pytest.raises(vgt.UnreachableError) as info:
        mod.inverse(geom, [[800.0, 0, 0], [3000.0, 0, 0]])
    np.testing.assert_allclose(info.value.point, [3000.0, 0, 0])


def test_forward_rejects_unassemblable(geom):
    with pytest.raises(vgt.AssemblyError, match="triangle inequality"):
        mod.forward(geom, [100, 100, 900])
    with pytest.raises(vgt.AssemblyError, match="no solution"):
        mod.forward(geom, [1200, 1200, 1200])
    with pytest.raises(vgt.InputError, match="finite"):
        mod.forward(geom, [np.nan, 500, 500])


def _multistart_modes(geom, lengths, k=14):
    grid = np.linspace(0.05, np.pi - 0.05, k)
    starts = np.stack(np.meshgrid(grid, grid, grid), -1).reshape(-1, 3)
    from scipy.optimize import root

    found = []
    for s in starts:
        sol = root(lambda th: mod.closure(geom, th, lengths) / (4 * 475.0**2), s, tol=1e-14)
        th = sol.x
        if not sol.success or np.abs(mod.closure(geom, th, lengths)).max() > 1e-6:
            continue
        if np.all((th > 1e-3) & (th < np.pi - 1e-3)) and not any(
            np.abs(th - f).max() < 1e-6 for f in found
        ):
            found.append(th)
    return np.array(found).reshape(-1, 3)


@pytest.mark.parametrize(
    "lengths", [[500, 560, 620], [300, 500, 600], [600, 400, 450], [200, 200, 200], [250, 300, 280]]
)
def test_forward_all_finds_every_multistart_solution(geom, lengths):
    lengths = np.array(lengths, float)
    modes = mod.forward_all(geom, lengths)
    scale = 4 * 475.0**2
    assert np.abs(mod.closure(geom, modes.angles, lengths)).max() / scale <= 1e-9
    found = _multistart_modes(geom, lengths)
    for th in found:
        assert np.abs(modes.angles - th).max(axis=1).min() < 1e-6, np.degrees(th)
    # the forward solution is one of them, marked as the assembly branch
    ok_fwd = mod.forward_angles(geom, lengths)[1]
    if ok_fwd:
        fwd = mod.forward(geom, lengths)
        np.testing.assert_allclose(modes.angles[modes.assembly], fwd.angles, atol=1e-9)


def test_forward_all_in_stroke_has_the_assembly_branch(geom, rng):
    for lengths in rng.uniform(geom.actuator_min, geom.actuator_max, (10, 3)):
        modes = mod.forward_all(geom, lengths)
        assert modes.assembly >= 0
        assert np.all(modes.angles[modes.assembly] > np.pi / 2)
        assert modes.residual.max() <= 1e-9


def _rot_log_rate(r_plus, r_minus, r0, h):
    dr = (r_plus - r_minus) / (2 * h) @ r0.T
    return np.array([dr[2, 1], dr[0, 2], dr[1, 0]])


def test_module_jacobian_matches_finite_differences(geom, rng):
    for lengths in rng.uniform(geom.actuator_min, geom.actuator_max, (5, 3)):
        j_pos, j_rot = mod.jacobian(geom, lengths)
        pose = mod.forward(geom, lengths)
        h = 1e-4
        for k in range(3):
            dl = np.zeros(3)
            dl[k] = h
            p, m = mod.forward(geom, lengths + dl), mod.forward(geom, lengths - dl)
            np.testing.assert_allclose(j_pos[:, k], (p.top - m.top) / (2 * h), rtol=1e-6, atol=1e-6)
            rate = _rot_log_rate(p.rotation, m.rotation, pose.rotation, h)
            np.testing.assert_allclose(j_rot[:, k], rate, rtol=1e-6, atol=1e-9)


def test_stroke_violations(geom):
    mask = mod.stroke_violations(geom, [[480, 500, 700], [500, 500, 500]])
    assert mask.tolist() == [[True, False, True], [False, False, False]]


def test_one_module_and_batch_forward_agree(geom, rng):
    lengths = rng.uniform(400, 750, (200, 3))
    batch = mod.forward(geom, lengths)
    for k in (0, 57, 199):
        one = mod.forward(geom, lengths[k])
        np.testing.assert_allclose(one.top, batch.top[k], atol=1e-9)
        np.testing.assert_allclose(one.rotation, batch.rotation[k], atol=1e-12)
        assert one.residual <= 1e-12


def test_pose_derivatives_match_finite_differences(geom, rng):
    lengths = rng.uniform(geom.actuator_min, geom.actuator_max, (4, 3))
    theta = mod.forward(geom, lengths).angles
    der = mod.pose_derivatives(geom, lengths, theta)
    h = 1e-4
    for k in range(3):
        dl = np.zeros(3)
        dl[k] = h
        p, m = mod.forward(geom, lengths + dl), mod.forward(geom, lengths - dl)
        fd = {
            "angles": (p.angles - m.angles) / (2 * h),
            "middle": (p.middle - m.middle) / (2 * h),
            "normal": (p.normal - m.normal) / (2 * h),
            "top": (p.top - m.top) / (2 * h),
        }
        h_plus = p.middle + geom.joint_offset * p.normal[:, None, :]
        h_minus = m.middle + geom.joint_offset * m.normal[:, None, :]
        fd["offset"] = (h_plus - h_minus) / (2 * h)
        for name, want in fd.items():
            got = getattr(der, name)[..., k]
            np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7, err_msg=name)
        for b in range(len(lengths)):
            rate = _rot_log_rate(
                p.rotation[b], m.rotation[b], mod.forward(geom, lengths[b]).rotation, h
            )
            np.testing.assert_allclose(der.omega[b, :, k], rate, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("axis", [-1, -2])
def test_cross3_is_the_cross_product(rng, axis):
    a, b = rng.normal(size=(2, 5, 3, 4))
    if axis == -1:
        a, b = a[..., :3], b[..., 1:]
    np.testing.assert_allclose(mod.cross3(a, b, axis=axis), np.cross(a, b, axis=axis), atol=1e-15)
