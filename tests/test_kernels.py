"""The compiled kernels (vgt.kernels) against independent oracles.

The oracles: the former numpy model (tests/support/module_oracle.py, with its
own vectorised arithmetic and LAPACK's solve), and central finite differences. The
truss solved from member lengths alone (tests/support/truss_oracle.py) checks
the same kernels through vgt.module and vgt.chain in test_module.py and
test_chain.py.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import vgt
from vgt import module as mod
from vgt.kernels import kinematics as k
from vgt.truss import world_joints

from tests.support import chain_oracle
from tests.support import module_oracle as oracle
from tests.support.numerics import central_diff


@pytest.fixture(scope="module")
def g():
    return vgt.paper_example().module


def _lengths(rng, b, lo=-50.0, hi=50.0):
    geom = vgt.paper_example().module
    return rng.uniform(geom.actuator_min + lo, geom.actuator_max + hi, (b, 3))


def test_kernels_import_nothing_from_vgt():
    """The bottom layer: each extension module loads alone, with no other vgt module."""
    import vgt.kernels.kinematics as mod_k

    name = "vgt.kernels.kinematics"
    code = (
        "import importlib.util, sys; "
        f"spec = importlib.util.spec_from_file_location({name!r}, {mod_k.__file__!r}); "
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m); "
        f"print(m.PARAM_SIZE, [n for n in sys.modules if n.startswith('vgt') and n != {name!r}])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["32", "[]"]


def test_packed_geometry_layout(g):
    p = g.packed
    assert p.shape == (k.PARAM_SIZE,) and not p.flags.writeable
    assert p[k.P_N] == g.N and p[k.P_R] == g.r
    assert (p[k.P_BATTEN], p[k.P_LONGERON], p[k.P_OFFSET]) == (475.0, 475.0, 82.0)
    np.testing.assert_array_equal(p[k.P_MID : k.P_MID + 9].reshape(3, 3), g.midpoints)
    np.testing.assert_array_equal(p[k.P_INWARD : k.P_INWARD + 9].reshape(3, 3), g.inward)
    np.testing.assert_array_equal(p[k.P_VERT : k.P_VERT + 9].reshape(3, 3), g.vertices)


@pytest.mark.parametrize("spread", [(-50.0, 50.0), (-300.0, 350.0)])
def test_forward_matches_the_numpy_oracle(g, spread):
    rng = np.random.default_rng(1)
    lengths = _lengths(rng, 3000, *spread)
    theta_o, ok_o = oracle.forward_angles(g, lengths)
    theta, ok = mod.forward_angles(g, lengths)
    np.testing.assert_array_equal(ok, ok_o)
    assert ok.sum() > 1000
    np.testing.assert_allclose(theta[ok], theta_o[ok], rtol=0, atol=1e-9)
    assert np.all(np.isnan(theta[~ok]))
    pose = mod.forward(g, lengths[ok])
    top, rot, middle, normal = oracle.pose_from_angles(g, theta_o[ok])
    np.testing.assert_allclose(pose.top, top, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(pose.rotation, rot, rtol=0, atol=1e-10)
    np.testing.assert_allclose(pose.middle, middle, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(pose.normal, normal, rtol=0, atol=1e-10)
    assert pose.residual.max() <= 1e-12
    np.testing.assert_allclose(
        pose.residual, oracle.length_residual(g, pose.angles, lengths[ok]), rtol=0, atol=1e-15
    )


def test_continuation_is_taken_and_matches_the_oracle(g):
    """Lengths far outside the stroke, where Newton from the symmetric start leaves the branch."""
    rng = np.random.default_rng(2)
    lengths = rng.uniform(200.0, 1000.0, (4000, 3))
    start = oracle.symmetric_angle(g, lengths.mean(axis=1))
    start = np.where(np.isfinite(start), start, np.arccos(-1 / 3))
    theta_n, ok_n = oracle.newton(g, np.repeat(start[:, None], 3, axis=1), lengths)
    direct = ok_n & oracle._on_branch(theta_n)
    theta_o, ok_o = oracle.forward_angles(g, lengths)
    continued = ok_o & ~direct
    assert continued.sum() > 500  # the continuation path is exercised
    theta, ok = mod.forward_angles(g, lengths)
    np.testing.assert_array_equal(ok, ok_o)
    np.testing.assert_allclose(theta[continued], theta_o[continued], rtol=0, atol=1e-9)
    # and they are solutions: the middle nodes are the actuator lengths apart
    middle = oracle.middle_nodes(g, theta[continued])
    np.testing.assert_allclose(oracle.actuator_lengths(middle), lengths[continued], rtol=1e-11)


def test_forward_from_given_angles_matches_the_oracle(g):
    rng = np.random.default_rng(3)
    lengths = _lengths(rng, 500)
    start = oracle.forward_angles(g, lengths)[0] + rng.normal(0, 0.05, (500, 3))
    start[::7, 1] = np.nan  # non-finite starts begin at arccos(-1/3)
    theta_o, ok_o = oracle.forward_angles(g, lengths, start)
    theta, ok = mod.forward_angles(g, lengths, start)
    np.testing.assert_array_equal(ok, ok_o)
    np.testing.assert_allclose(theta[ok], theta_o[ok], rtol=0, atol=1e-9)


def test_forward_statuses(g):
    lengths = np.array(
        [[500.0, 560.0, 620.0], [0.0, 500.0, 500.0], [100.0, 100.0, 250.0], [500, -1.0, 500]]
    )
    theta, ok = mod.forward_angles(g, lengths)
    np.testing.assert_array_equal(ok, [True, False, False, False])
    assert np.isnan(theta[1:]).all()
    # the errors name the first offending row: non-positive before the triangle inequality
    with pytest.raises(vgt.AssemblyError, match="must be > 0") as err:
        mod.forward(g, lengths[[0, 2, 3]], module=4)
    assert err.value.module == 4
    np.testing.assert_array_equal(err.value.lengths, [500, -1.0, 500])
    with pytest.raises(vgt.AssemblyError, match="triangle inequality"):
        mod.forward(g, lengths[[0, 2]])


def test_forward_batch_shapes(g):
    rng = np.random.default_rng(4)
    lengths = _lengths(rng, 24).reshape(2, 4, 3, 3)
    pose = mod.forward(g, lengths)
    assert pose.top.shape == (2, 4, 3, 3) and pose.rotation.shape == (2, 4, 3, 3, 3)
    assert pose.residual.shape == (2, 4, 3)
    flat = mod.forward(g, lengths.reshape(-1, 3))
    np.testing.assert_array_equal(pose.top.reshape(-1, 3), flat.top)
    one = mod.forward(g, lengths[1, 2, 0])
    assert one.top.shape == (3,) and isinstance(one.residual, np.float64)
    empty = mod.forward(g, np.zeros((0, 3)))
    assert empty.top.shape == (0, 3)
    with pytest.raises(vgt.InputError, match="initial"):
        mod.forward(g, lengths, initial=np.zeros(4))


def test_newton_matches_the_oracle_from_any_start(g):
    rng = np.random.default_rng(5)
    lengths = _lengths(rng, 2000)
    start = rng.uniform(-np.pi, np.pi, (2000, 3))
    theta_o, ok_o = oracle.newton(g, start, lengths, iters=30)
    theta, ok = mod.forward_kinematics.newton(g, start, lengths, iters=30)
    # chaotic starts may end differently by rounding; nearly all agree exactly
    agree = ok == ok_o
    assert agree.mean() > 0.99 and ok.sum() > 500
    both = ok & ok_o
    close = np.max(np.abs(theta[both] - theta_o[both]), axis=1) < 1e-9
    assert close.mean() > 0.99
    res = oracle.closure_cs(g, np.cos(theta), np.sin(theta), lengths) / (4 * lengths**2)
    assert np.max(np.abs(res[ok])) <= 4e-12


def test_inverse_matches_the_numpy_oracle(g):
    rng = np.random.default_rng(6)
    tops = mod.forward(g, _lengths(rng, 2000, -100.0, 100.0)).top
    tops = np.concatenate([tops, rng.uniform(-900, 1200, (2000, 3))])
    tops[0] = 0.0
    lengths_o, theta_o, code_o = oracle.inverse(g, tops)
    theta, code = mod.inverse_angles(g, tops)
    np.testing.assert_array_equal(code, code_o)
    assert (code == 0).sum() > 2000 and set(np.unique(code)) >= {0, 1, 2, 3, 4}
    good = code == 0
    np.testing.assert_allclose(theta[good], theta_o[good], rtol=0, atol=1e-9)
    assert np.isnan(theta[~good]).all()
    lengths = mod.inverse(g, tops[good])
    np.testing.assert_allclose(lengths, lengths_o[good], rtol=1e-10)
    with pytest.raises(vgt.UnreachableError) as err:
        mod.inverse(g, tops, module=2)
    first = int(np.argmax(~good))
    assert err.value.module == 2
    np.testing.assert_array_equal(err.value.point, tops[first])


def test_pose_matches_the_numpy_oracle(g):
    rng = np.random.default_rng(7)
    theta = rng.uniform(0.3, 3.0, (1000, 3))
    pose = mod.pose_from_angles(g, theta)
    top, rot, middle, normal = oracle.pose_from_angles(g, theta)
    np.testing.assert_allclose(pose.top, top, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(pose.rotation, rot, rtol=0, atol=1e-10)
    np.testing.assert_allclose(pose.middle, middle, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(pose.normal, normal, rtol=0, atol=1e-10)
    np.testing.assert_allclose(mod.middle_nodes(g, theta), middle, rtol=1e-12, atol=1e-9)


def test_pose_derivatives_match_the_numpy_oracle(g):
    rng = np.random.default_rng(8)
    lengths = _lengths(rng, 1000)
    theta = mod.forward(g, lengths).angles
    der = mod.pose_derivatives(g, lengths, theta)
    want = oracle.pose_derivatives(g, lengths, theta)
    fields = ("angles", "middle", "offset", "normal", "top", "omega")
    for name, ref in zip(fields, want, strict=True):
        got = getattr(der, name)
        assert got.shape == ref.shape, name
        scale = np.max(np.abs(ref))
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10 * scale, err_msg=name)


def test_jacobian_matches_finite_differences_of_forward(g):
    rng = np.random.default_rng(9)
    for lengths in _lengths(rng, 5):
        j_pos, j_rot = mod.jacobian(g, lengths)
        pose = mod.forward(g, lengths)

        def top(x):
            return mod.forward(g, x).top

        np.testing.assert_allclose(j_pos, central_diff(top, lengths, 1e-4), atol=1e-6)

        def rotvec(x, r0=pose.rotation):
            # small rotation R0^T R(x) as its axial vector, in the top frame
            d = r0.T @ mod.forward(g, x).rotation
            return 0.5 * np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])

        # omega is in the local (bottom) frame: R0 maps the top-frame rate to it
        np.testing.assert_allclose(
            j_rot, pose.rotation @ central_diff(rotvec, lengths, 1e-4), atol=1e-8
        )


def test_degenerate_inputs_give_nan_not_errors(g):
    theta = np.array([[np.pi / 2, np.pi / 2, np.pi / 2]])  # a possible plane, for the record
    der = mod.pose_derivatives(g, np.full((1, 3), 500.0), np.full((1, 3), np.nan))
    assert np.isnan(der.top).all() and np.isnan(der.angles).all()
    assert np.isfinite(mod.pose_from_angles(g, theta).top).all()


def test_kernels_check_their_array_shapes(g):
    p = g.packed
    with pytest.raises(ValueError, match="p: expected"):
        k.inverse(
            np.zeros(3), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1, np.int64)
        )
    with pytest.raises(ValueError, match="lengths: expected 2 rows"):
        k.inverse(p, np.zeros((2, 3)), np.zeros((1, 3)), np.zeros((2, 3)), np.zeros(2, np.int64))


# ----------------------------------------------------------------------------- chains


def _chains(rng, shape, n):
    return _lengths(rng, int(np.prod(shape)) * n).reshape(*shape, n, 3)


@pytest.mark.parametrize(("shape", "n"), [((), 1), ((), 5), ((7,), 3), ((2, 3), 12)])
def test_chain_fk_matches_the_chain_oracle(g, shape, n):
    rng = np.random.default_rng(20 + n)
    act = _chains(rng, shape, n)
    pose = vgt.chain.chain_fk(g, act)
    nodes, rots, theta, residual, ok = chain_oracle.chain_fk(g, act)
    assert ok.all()
    np.testing.assert_allclose(pose.angles, theta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(pose.nodes, nodes, rtol=1e-10, atol=1e-8)
    np.testing.assert_allclose(pose.rotations, rots, rtol=0, atol=1e-10)
    np.testing.assert_allclose(pose.residual, residual, rtol=0, atol=1e-15)
    assert np.shape(pose.residual) == shape
    # from given angles too
    again = vgt.chain.chain_fk(g, act + 0.5, initial=pose.angles)
    want = chain_oracle.chain_fk(g, act + 0.5, pose.angles)
    np.testing.assert_allclose(again.nodes, want[0], rtol=1e-10, atol=1e-8)


def test_chain_fk_names_the_first_bad_module_across_the_batch(g):
    act = np.full((3, 4, 3), 560.0)
    act[2, 1] = [100.0, 100.0, 250.0]  # triangle inequality, module 2 of chain 3
    act[0, 3] = [0.0, 500.0, 500.0]  # non-positive, module 4 of chain 1
    with pytest.raises(vgt.AssemblyError, match="must be > 0") as err:
        vgt.chain.chain_fk(g, act)
    assert err.value.module == 1  # the first module bad in any chain
    np.testing.assert_array_equal(err.value.lengths, [0.0, 500.0, 500.0])


@pytest.mark.parametrize(("shape", "n"), [((), 1), ((), 6), ((5,), 4), ((2, 2), 9)])
def test_chain_ik_and_frames_match_the_chain_oracle(g, shape, n):
    rng = np.random.default_rng(30 + n)
    act = _chains(rng, shape, n)
    nodes = vgt.chain.chain_fk(g, act).nodes
    got = vgt.chain.chain_ik(g, nodes)
    want, code = chain_oracle.chain_ik(g, nodes)
    assert not code.any()
    np.testing.assert_allclose(got, want, rtol=1e-10)
    np.testing.assert_allclose(got, act, rtol=1e-10)
    np.testing.assert_allclose(
        vgt.chain.rotations_from_nodes(nodes), chain_oracle.rotations_from_nodes(nodes), atol=1e-12
    )
    np.testing.assert_allclose(
        vgt.chain.local_tops(nodes), chain_oracle.local_tops(nodes), rtol=1e-12, atol=1e-9
    )


def test_chain_ik_names_the_first_unreachable_module_across_the_batch(g):
    nodes = np.array(vgt.chain.chain_fk(g, np.full((3, 4, 3), 560.0)).nodes)
    nodes[2, 2] = nodes[2, 1] - (nodes[2, 2] - nodes[2, 1])  # folded back: module 3, chain 3
    with pytest.raises(vgt.UnreachableError, match="behind the base") as err:
        vgt.chain.chain_ik(g, nodes)
    assert err.value.module == 2
    np.testing.assert_allclose(err.value.point, chain_oracle.local_tops(nodes)[2, 2], atol=1e-9)


@pytest.mark.parametrize(("shape", "n"), [((), 1), ((), 5), ((3,), 7)])
def test_chain_jacobian_matches_the_chain_oracle(g, shape, n):
    rng = np.random.default_rng(40 + n)
    act = _chains(rng, shape, n)
    pose = vgt.chain.chain_fk(g, act)
    got = vgt.chain.chain_jacobian(g, act, pose)
    want = chain_oracle.chain_jacobian(g, act, pose.nodes, pose.rotations, pose.angles)
    assert got.shape == (*shape, 6, 3 * n)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * np.max(np.abs(want)))


@pytest.mark.parametrize(("shape", "n"), [((), 1), ((), 4), ((2, 3), 6)])
def test_world_joints_match_the_chain_oracle(g, shape, n):
    rng = np.random.default_rng(50 + n)
    pose = vgt.chain.chain_fk(g, _chains(rng, shape, n))
    points, parent = world_joints(g, pose)
    want_points, want_parent = chain_oracle.world_joints(g, pose.nodes, pose.rotations, pose.angles)
    assert points.shape == (*shape, 9 * n + 3, 3)
    np.testing.assert_allclose(points, want_points, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(parent, want_parent, rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------- closure equations


def test_closure_equations_match_the_oracle_and_differences(g):
    rng = np.random.default_rng(70)
    theta = rng.uniform(-np.pi, np.pi, (200, 3))
    lengths = _lengths(rng, 200)
    want = oracle.closure_cs(g, np.cos(theta), np.sin(theta), lengths)
    np.testing.assert_allclose(mod.closure(g, theta, lengths), want, rtol=1e-12, atol=1e-6)
    # broadcasting one length triple over many angles
    np.testing.assert_allclose(
        mod.closure(g, theta, lengths[0]),
        oracle.closure_cs(g, np.cos(theta), np.sin(theta), lengths[0]),
        rtol=1e-12,
        atol=1e-6,
    )
    jac = mod.closure_jacobian(g, theta)
    np.testing.assert_allclose(jac, oracle.closure_jacobian(g, theta), rtol=1e-12, atol=1e-6)
    for row in range(3):
        fd = central_diff(lambda t, r=row: mod.closure(g, t, lengths[r]), theta[row], 1e-6)
        np.testing.assert_allclose(jac[row], fd, rtol=1e-7, atol=1e-3)
    sym = mod.symmetric_angle(g, lengths.reshape(20, 10, 3))
    assert sym.shape == (20, 10, 3)
    np.testing.assert_allclose(
        sym, oracle.symmetric_angle(g, lengths.reshape(20, 10, 3)), atol=1e-14
    )
    assert np.isnan(mod.symmetric_angle(g, 5000.0))
    straight = mod.symmetric_angle(g, 475.0)
    assert straight == pytest.approx(np.arccos(-1 / 3), abs=1e-12)  # l = l0: 109.47 deg
