"""Chains: fk against the independent truss oracle, ik round trips, Jacobian, members."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import vgt
from vgt.chain import chain_fk, chain_ik, chain_jacobian
from vgt.truss import truss_members

from tests.support.truss_oracle import solve_truss_chain


@pytest.mark.parametrize("n", [1, 2, 4, 7, 10])
def test_fk_matches_truss_solved_from_member_lengths(geom, rng, n):
    act = rng.uniform(geom.actuator_min, geom.actuator_max, (n, 3))
    pose = chain_fk(geom, act)
    truss = solve_truss_chain(geom.batten, geom.longeron, geom.joint_offset, act)
    assert truss.residual < 1e-9
    np.testing.assert_allclose(pose.nodes, truss.nodes, atol=1e-8)
    np.testing.assert_allclose(pose.rotations, truss.rotations, atol=1e-10)
    if n >= 3:  # the chains bend out of one plane
        dev = np.linalg.svd(pose.nodes - pose.nodes.mean(0), compute_uv=False)[-1]
        assert dev > 1.0


def test_members_match_the_truss_oracle(geom, rng):
    act = rng.uniform(geom.actuator_min, geom.actuator_max, (4, 3))
    ours = truss_members(geom, act).segments
    theirs = (
        solve_truss_chain(geom.batten, geom.longeron, geom.joint_offset, act).members().segments
    )
    assert len(ours) == len(theirs)
    # same set of segments (either orientation)
    for seg in theirs:
        d = np.minimum(
            np.abs(ours - seg).max(axis=(1, 2)), np.abs(ours - seg[::-1]).max(axis=(1, 2))
        )
        assert d.min() < 1e-7


def test_member_lengths(geom, rng):
    m = truss_members(geom, rng.uniform(500, 650, (5, 3)))
    length = np.linalg.norm(m.segments[:, 1] - m.segments[:, 0], axis=-1)
    np.testing.assert_allclose(length[m.kind == "batten"], geom.batten)
    np.testing.assert_allclose(length[m.kind == "longeron"], geom.longeron)
    np.testing.assert_allclose(length[m.kind == "offset"], geom.joint_offset)
    assert len(m.label) == 3 + 5 * 21


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, (6, 3), elements=st.floats(495.0, 660.0)))
def test_ik_of_fk_is_identity(act):
    geom = vgt.paper_example().module
    nodes = chain_fk(geom, act).nodes
    np.testing.assert_allclose(chain_ik(geom, nodes), act, atol=1e-8)


def test_batch_fk_ik(geom, rng):
    act = rng.uniform(geom.actuator_min, geom.actuator_max, (50, 4, 3))
    pose = chain_fk(geom, act)
    assert pose.nodes.shape == (50, 4, 3) and pose.rotations.shape == (50, 4, 3, 3)
    for b in (0, 17, 49):
        np.testing.assert_allclose(pose.nodes[b], chain_fk(geom, act[b]).nodes, atol=1e-12)
    np.testing.assert_allclose(chain_ik(geom, pose.nodes), act, atol=1e-8)


def test_two_angle_model_would_be_wrong_out_of_plane(geom, rng):
    """Guards the full-rotation chain: dropping the twist (paper eqs 8-10) changes lengths."""
    act = rng.uniform(520, 640, (3, 3))
    nodes = chain_fk(geom, act).nodes
    # frames built from the normals only, with no twist: rotate n0 onto n_i minimally
    n_prev = np.array([1.0, 0, 0])
    rot, origin, lengths = np.eye(3), np.zeros(3), []
    from scipy.spatial.transform import Rotation

    for i in range(3):
        local = rot.T @ (nodes[i] - origin)
        lengths.append(vgt.module.inverse(geom, local))
        u = (nodes[i] - origin) / np.linalg.norm(nodes[i] - origin)
        n_new = 2 * (u @ n_prev) * u - n_prev
        rot = Rotation.align_vectors([n_new], [[1.0, 0, 0]])[0].as_matrix()
        origin, n_prev = nodes[i], n_new
    assert np.abs(np.array(lengths) - act).max() > 1e-3


def test_chain_jacobian_matches_finite_differences(geom, rng):
    act = rng.uniform(geom.actuator_min, geom.actuator_max, (4, 3))
    jac = chain_jacobian(geom, act)
    pose = chain_fk(geom, act)
    h = 1e-4
    flat = act.ravel()
    for k in range(flat.size):
        dp, dm = flat.copy(), flat.copy()
        dp[k] += h
        dm[k] -= h
        p, m = chain_fk(geom, dp.reshape(4, 3)), chain_fk(geom, dm.reshape(4, 3))
        np.testing.assert_allclose(jac[:3, k], (p.tip - m.tip) / (2 * h), rtol=1e-6, atol=1e-6)
        dr = (p.rotations[-1] - m.rotations[-1]) / (2 * h) @ pose.rotations[-1].T
        np.testing.assert_allclose(jac[3:, k], [dr[2, 1], dr[0, 2], dr[1, 0]], rtol=1e-6, atol=1e-9)


def test_ik_names_the_unreachable_module(geom):
    nodes = [[800.0, 0, 0], [1600.0, 0, 0], [4000.0, 0, 0]]
    with pytest.raises(vgt.UnreachableError) as info:
        chain_ik(geom, nodes)
    assert info.value.module == 2
    assert "module 3" in str(info.value)


def test_fk_names_the_unassemblable_module(geom):
    with pytest.raises(vgt.AssemblyError) as info:
        chain_fk(geom, [[500, 500, 500], [100, 100, 900]])
    assert info.value.module == 1


def test_scene_api_checks_module_count(scene):
    with pytest.raises(vgt.InputError, match="expected shape"):
        vgt.fk(scene, np.full((2, 3), 500.0))
    kin = vgt.fk(scene, np.full((3, 3), 500.0))
    np.testing.assert_allclose(vgt.ik(scene, kin.nodes), 500.0, atol=1e-9)


@pytest.mark.parametrize("offset", [82.0, 0.0])
def test_member_table_ends_are_the_member_lengths(offset):
    from vgt.truss import MEMBER_KINDS, member_table, world_joints

    geom = vgt.ModuleGeometry(475.0, 475.0, offset, 400.0, 700.0)
    act = np.array([[500.0, 560.0, 620.0], [610.0, 540.0, 580.0], [520.0, 520.0, 650.0]])
    table = member_table(3, offset > 0)
    assert table is member_table(3, offset > 0)
    assert len(table) == 3 + 3 * (18 + (3 if offset > 0 else 0))
    assert set(table.kind) <= set(MEMBER_KINDS)
    points, _ = world_joints(geom, chain_fk(geom, act))
    assert points.shape == (9 * 3 + 3, 3)
    seg = points[table.ends]
    length = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=-1)
    want = {"batten": 475.0, "longeron": 475.0, "offset": offset}
    for e, kind in enumerate(table.kind):
        if kind == "actuator":
            module, k = table.module[e], int(table.label[e][-1]) - 1
            assert length[e] == pytest.approx(act[module, k], rel=1e-10)
        else:
            assert length[e] == pytest.approx(want[kind], rel=1e-10), table.label[e]


def test_one_chain_ik_matches_the_batch_path(geom):
    G = geom
    rng = np.random.default_rng(11)
    for n in range(1, 9):
        act = rng.uniform(G.actuator_min, G.actuator_max, (4, n, 3))
        nodes = chain_fk(G, act).nodes
        batch = chain_ik(G, nodes)
        np.testing.assert_allclose(batch, act, rtol=0, atol=1e-8)
        for k in range(4):
            np.testing.assert_allclose(chain_ik(G, nodes[k]), batch[k], rtol=0, atol=1e-9)


def test_small_chain_ik_names_the_unreachable_module(geom):
    from vgt.errors import UnreachableError

    G = geom
    nodes = chain_fk(G, np.full((3, 3), 560.0)).nodes.copy()
    nodes[2] = nodes[1] - (nodes[2] - nodes[1])  # module 3 folded back behind its base
    with pytest.raises(UnreachableError) as err:
        chain_ik(G, nodes)
    assert err.value.module == 2
