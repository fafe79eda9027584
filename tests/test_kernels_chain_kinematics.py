"""The compiled chain kinematics (vgt.planning.physical.chain_kernels) against numpy.

Oracles: :func:`vgt.chain.chain_fk` + :func:`vgt.truss.world_joints` (frames,
joints), :func:`vgt.module.forward_kinematics.newton` (the Newton verdict),
:func:`vgt.module.pose_derivatives` (first derivatives),
:meth:`ChainModel.local_second` and central differences of the first
derivatives (second derivatives), on seeded random configurations of three
geometries.
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.chain import chain_fk
from vgt.errors import AssemblyError
from vgt.kernels.kinematics import P_INWARD, P_MID, P_N, P_OFFSET, P_R, P_VERT
from vgt.module import forward, pose_derivatives, symmetric_angle
from vgt.module.forward_kinematics import newton
from vgt.planning.physical.chain_kernels import chain_derivatives, chain_second, chain_state
from vgt.scene import Scene
from vgt.truss import world_joints

from tests.support.chain_model_oracle import FD_STEP, ChainModel

GEOMETRIES = {
    "paper": vgt.paper_example().module,
    "no-offset": vgt.ModuleGeometry(475.0, 475.0, 0.0, *vgt.paper_example().module.stroke),
    "slender": vgt.ModuleGeometry(1.0, 1.3, 0.15, 1.0, 1.4),
}
SIZES = [1, 3, 8, 20]


def _random_act(geom, n, rng, margin=0.0):
    lo, hi = geom.actuator_min + margin, geom.actuator_max - margin
    return rng.uniform(lo, hi, (n, 3))


def _assert_close(got, want, rel):
    """``max |got - want| <= rel * max(|want|, 1e-300)`` (both finite, same shape)."""
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape
    assert np.all(np.isfinite(got))
    scale = max(float(np.abs(want).max()), 1e-300)
    err = float(np.abs(got - want).max())
    assert err <= rel * scale, f"max error {err:.3g} > {rel:g} * {scale:.3g}"


def _assert_state_matches_numpy(geom, act, theta0):
    state = chain_state(geom, act, theta0)
    assert state is not None
    pose = chain_fk(geom, act, initial=theta0)
    points, parent = world_joints(geom, pose)
    _assert_close(state.theta, pose.angles, 1e-12)
    _assert_close(state.nodes, pose.nodes, 1e-12)
    _assert_close(state.rotations, pose.rotations, 1e-12)
    _assert_close(state.parent, parent, 1e-12)
    _assert_close(state.points, points, 1e-12)
    assert state.residual <= 4e-12
    assert abs(state.residual - float(pose.residual)) <= 1e-12
    return state


# ----------------------------------------------------------------------------- geometry packing


@pytest.mark.parametrize("name", sorted(GEOMETRIES))
def test_the_packed_geometry_holds_its_constants(name):
    geom = GEOMETRIES[name]
    packed = geom.packed
    assert not packed.flags.writeable  # shared by every kernel call of this geometry
    assert packed[P_N] == geom.N and packed[P_R] == geom.r
    assert packed[P_OFFSET] == geom.joint_offset
    assert np.array_equal(packed[P_MID : P_MID + 9].reshape(3, 3), geom.midpoints)
    assert np.array_equal(packed[P_INWARD : P_INWARD + 9].reshape(3, 3), geom.inward)
    assert np.array_equal(packed[P_VERT : P_VERT + 9].reshape(3, 3), geom.vertices)


# ----------------------------------------------------------------------------- chain_state


@pytest.mark.parametrize("name", sorted(GEOMETRIES))
@pytest.mark.parametrize("n", SIZES)
def test_chain_state_matches_chain_fk_from_the_symmetric_start(name, n):
    geom = GEOMETRIES[name]
    rng = np.random.default_rng(100 + n)
    for _ in range(6):
        act = _random_act(geom, n, rng)
        _assert_state_matches_numpy(geom, act, None)
        # the same start passed explicitly: the symmetric module of each mean length
        sym = np.repeat(symmetric_angle(geom, act.mean(axis=1))[:, None], 3, axis=1)
        _assert_state_matches_numpy(geom, act, sym)


@pytest.mark.parametrize("name", sorted(GEOMETRIES))
@pytest.mark.parametrize("n", SIZES)
def test_chain_state_matches_chain_fk_from_a_neighbouring_configuration(name, n):
    geom = GEOMETRIES[name]
    rng = np.random.default_rng(200 + n)
    width = geom.actuator_max - geom.actuator_min
    for step in (1e-6, 1e-3, 0.05):
        act = _random_act(geom, n, rng, margin=0.05 * width)
        theta0 = chain_fk(geom, act).angles
        moved = act + rng.uniform(-step, step, act.shape) * width
        _assert_state_matches_numpy(geom, moved, theta0)


@pytest.mark.parametrize("name", sorted(GEOMETRIES))
def test_chain_state_matches_chain_fk_at_the_stroke_ends(name):
    geom = GEOMETRIES[name]
    rng = np.random.default_rng(7)
    lo, hi = geom.actuator_min, geom.actuator_max
    tiny = 1e-9 * (hi - lo)
    corners = np.array([[a, b, c] for a in (lo, hi) for b in (lo, hi) for c in (lo, hi)])
    for act in (corners, corners + tiny, corners[::-1] - tiny):
        _assert_state_matches_numpy(geom, act, None)
    mixed = np.where(rng.random((20, 3)) < 0.5, lo, hi)
    _assert_state_matches_numpy(geom, mixed, None)
    _assert_state_matches_numpy(geom, mixed, chain_fk(geom, corners[:1].repeat(20, 0)).angles)


@pytest.mark.parametrize("name", sorted(GEOMETRIES))
def test_chain_state_fails_exactly_where_numpy_newton_does(name):
    """None iff numpy's Newton from the same start misses the branch; else the same answer."""
    geom = GEOMETRIES[name]
    rng = np.random.default_rng(11)
    n_fail = 0
    for trial in range(40):
        act = _random_act(geom, 1, rng)
        spread = 0.6 if trial % 2 else 3.0  # near the branch, or anywhere
        theta0 = chain_fk(geom, act).angles + rng.uniform(-spread, spread, (1, 3))
        theta, ok = newton(geom, theta0, act)
        ok &= np.all((theta > 0.5 * np.pi) & (theta < np.pi), axis=-1)
        state = chain_state(geom, act, theta0)
        assert (state is not None) == bool(ok[0])
        if state is None:
            n_fail += 1
            # the fallback the caller takes: numpy continuation finds the branch
            _assert_close(
                chain_fk(geom, act, initial=theta0).angles, chain_fk(geom, act).angles, 1e-12
            )
        else:
            _assert_close(state.theta, theta, 1e-12)
    assert 0 < n_fail < 40


def test_chain_state_refuses_other_assembly_modes_as_start(geom):
    act = np.array([[560.0, 600.0, 630.0], [580.0, 580.0, 580.0]])
    modes = vgt.module.forward_all(geom, act[0], physical_only=False)
    others = modes.angles[~modes.physical]
    assert len(others) > 0
    for theta in others:
        start = np.vstack([theta, np.full(3, 2.0)])
        assert chain_state(geom, act, start) is None
        _assert_close(chain_fk(geom, act, initial=start).angles, chain_fk(geom, act).angles, 1e-12)


@pytest.mark.parametrize(
    "bad",
    [
        [100.0, 100.0, 300.0],  # triangle inequality broken
        [100.0, 200.0, 300.0],  # degenerate triangle (equality)
        [0.0, 500.0, 500.0],
        [-500.0, 500.0, 500.0],
    ],
)
def test_chain_state_returns_none_where_chain_fk_raises(geom, bad):
    act = np.array([[580.0, 580.0, 580.0], bad, [600.0, 560.0, 590.0]])
    with pytest.raises(AssemblyError):
        chain_fk(geom, act)
    assert chain_state(geom, act) is None
    assert chain_state(geom, act, np.full((3, 3), 2.0)) is None


def test_chain_state_replaces_non_finite_starts_as_numpy(geom):
    rng = np.random.default_rng(3)
    act = _random_act(geom, 4, rng)
    theta0 = chain_fk(geom, act).angles
    theta0[1, 2] = np.nan
    theta0[3] = np.inf
    _assert_state_matches_numpy(geom, act, theta0)


def test_chain_state_checks_shapes(geom):
    with pytest.raises(ValueError, match="act"):
        chain_state(geom, np.full((3,), 580.0))
    with pytest.raises(ValueError, match="theta0"):
        chain_state(geom, np.full((2, 3), 580.0), np.full((3, 3), 2.0))
    with pytest.raises(ValueError, match="theta"):
        chain_derivatives(geom, np.full((4, 3), 580.0), np.full((3, 3), 2.0))
    with pytest.raises(ValueError, match="theta"):
        chain_second(geom, np.full((4, 3), 580.0), np.full((5, 3), 2.0))


# ----------------------------------------------------------------------------- first derivatives


@pytest.mark.parametrize("name", sorted(GEOMETRIES))
@pytest.mark.parametrize("n", SIZES)
def test_chain_derivatives_match_pose_derivatives(name, n):
    geom = GEOMETRIES[name]
    rng = np.random.default_rng(300 + n)
    for margin in (0.0, 0.0, 0.0, 1e-9):
        act = _random_act(geom, n, rng, margin)
        theta = chain_fk(geom, act).angles
        ref = pose_derivatives(geom, act, theta)
        got = chain_derivatives(geom, act, theta)
        for value, want in zip(got, (ref.top, ref.omega, ref.middle, ref.offset), strict=True):
            _assert_close(value, want, 1e-11)


# ----------------------------------------------------------------------------- second derivatives


def _central_differences(geom, act, theta, h):
    """Central differences of chain_derivatives, each shifted chain re-solved by numpy."""
    n = act.shape[0]
    out = [np.empty((n, 3, 3, 3)), np.empty((n, 3, 3, 3))]
    out += [np.empty((n, 3, 3, 3, 3)), np.empty((n, 3, 3, 3, 3))]
    for a in range(3):
        step = np.zeros(3)
        step[a] = h
        plus = chain_derivatives(geom, act + step, forward(geom, act + step, theta).angles)
        minus = chain_derivatives(geom, act - step, forward(geom, act - step, theta).angles)
        for arr, p, m in zip(out, plus, minus, strict=True):
            arr[:, a] = (p - m) / (2 * h)
    return out


@pytest.mark.parametrize("name", sorted(GEOMETRIES))
@pytest.mark.parametrize("n", [1, 3, 8])
def test_exact_second_derivatives_match_central_differences(name, n):
    geom = GEOMETRIES[name]
    rng = np.random.default_rng(400 + n)
    h = 1e-4 * (geom.actuator_max - geom.actuator_min)
    for _ in range(3):
        act = _random_act(geom, n, rng, margin=2 * h)
        theta = chain_fk(geom, act).angles
        exact = chain_second(geom, act, theta)
        assert exact is not None
        coarse = _central_differences(geom, act, theta, 10 * h)
        fine = _central_differences(geom, act, theta, h)
        for got, big, small in zip(exact, coarse, fine, strict=True):
            _assert_close(got, small, 2e-8)
            # the error of the differences falls as h^2 towards the exact values
            scale = np.abs(got).max()
            assert np.abs(got - big).max() > 30 * np.abs(got - small).max() > 0
            assert np.abs(got - big).max() < 1e-5 * scale


def _local_second(geom, act):
    model = ChainModel(Scene(geom, act.shape[0]))
    pt = model.evaluate(act.ravel(), 0.0, 0.0)
    d2top, domega = model.local_second(pt)
    return pt.angles, (d2top, domega, pt.d2g, pt.d2h)


@pytest.mark.parametrize("name", sorted(GEOMETRIES))
@pytest.mark.parametrize("n", SIZES)
def test_second_derivatives_match_local_second(name, n):
    """The exact derivatives agree with local_second's central differences to their accuracy."""
    geom = GEOMETRIES[name]
    rng = np.random.default_rng(500 + n)
    h = FD_STEP * (geom.actuator_max - geom.actuator_min)
    for _ in range(2):
        act = _random_act(geom, n, rng, margin=2 * h)
        theta, want = _local_second(geom, act)
        for e, w in zip(chain_second(geom, act, theta), want, strict=True):
            _assert_close(e, w, 2e-9)
