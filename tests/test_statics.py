"""vgt.statics against independent oracles: virtual work on the truss oracle, joint equilibrium."""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.truss import member_table, truss_members

from tests.support.truss_oracle import solve_truss_chain

L0 = L = 475.0
LO, HI = 493.0157, 665.2070


def _scene(s: float, n: int = 3, stiffness: float | None = 2.0e4) -> vgt.Scene:
    loads = vgt.Loads(
        tip_force=[30.0, -400.0, 250.0], tip_moment=[2.0e4, -1.0e5, 6.0e4],
        actuator_stiffness=stiffness,
    )  # fmt: skip
    return vgt.Scene(vgt.ModuleGeometry(L0, L, s, LO, HI), n, loads=loads)


def _configs(rng, n: int, count: int) -> np.ndarray:
    return rng.uniform(510.0, 640.0, (count, n, 3))


def _oracle_pose(s: float, act: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sol = solve_truss_chain(L0, L, s, act)
    return sol.nodes[-1], sol.rotations[-1]


def _vee(w: np.ndarray) -> np.ndarray:
    a = 0.5 * (w - w.T)
    return np.array([a[2, 1], a[0, 2], a[1, 0]])


def _oracle_twist(s: float, act: np.ndarray, direction: np.ndarray, h: float) -> np.ndarray:
    """Tip twist (v, omega) per unit step along ``direction`` (n, 3): central differences."""
    tp, rp = _oracle_pose(s, act + h * direction)
    tm, rm = _oracle_pose(s, act - h * direction)
    return np.concatenate([(tp - tm) / (2 * h), _vee(rp @ rm.T) / (2 * h)])


@pytest.mark.parametrize("s", [82.0, 0.0])
def test_actuator_forces_do_the_virtual_work_of_the_load_on_the_oracle(rng, s):
    scene = _scene(s)
    act = _configs(rng, 3, 2)
    st = vgt.statics(scene, act)
    wrench = np.concatenate([scene.loads.tip_force, scene.loads.tip_moment])
    assert st.actuator_forces.shape == (2, 3, 3)
    for b in range(2):
        scale = np.abs(st.actuator_forces[b]).max()
        for _ in range(4):
            dl = rng.normal(size=(3, 3))
            work = wrench @ _oracle_twist(s, act[b], dl, 1e-3)
            assert work == pytest.approx(np.sum(st.actuator_forces[b] * dl), abs=1e-6 * scale)


def test_compression_of_a_straight_column_stretches_the_actuators():
    # equal actuators: a straight arm along +x; pushing the tip back puts every actuator in
    # tension (the middle triangle spreads as the module shortens), by symmetry equally
    scene = _scene(82.0, 2)
    st = vgt.statics(scene, np.full((2, 3), 560.0), force=[-1000.0, 0, 0], moment=[0, 0, 0])
    assert np.all(st.actuator_forces > 0)
    np.testing.assert_allclose(st.actuator_forces, st.actuator_forces[0, 0], rtol=1e-9)


def _joint_residuals(segments: np.ndarray, forces: np.ndarray, tol: float = 1e-6):
    """Merge member ends into joints by position; the members' pulls summed at each joint.

    Returns the joints (J, 3) and the sum of the member forces on each (J, 3).
    """
    joints: list[np.ndarray] = []
    index = []
    for p in segments.reshape(-1, 3):
        near = [j for j, q in enumerate(joints) if np.linalg.norm(p - q) < tol]
        if not near:
            joints.append(p)
        index.append(near[0] if near else len(joints) - 1)
    total = np.zeros((len(joints), 3))
    d = segments[:, 1] - segments[:, 0]
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    for e, f in enumerate(forces):  # a tension pulls each end towards the other
        total[index[2 * e]] += f * d[e]
        total[index[2 * e + 1]] -= f * d[e]
    return np.array(joints), total


def _at(joints: np.ndarray, p: np.ndarray) -> int:
    return int(np.argmin(np.linalg.norm(joints - p, axis=1)))


def test_member_forces_balance_every_joint_of_the_pin_jointed_truss(rng):
    # s = 0: a plain pin-jointed truss; every joint but the base's is in equilibrium with
    # the member forces alone, the end plate's joints with the load's share
    n = 3
    scene = _scene(0.0, n)
    act = _configs(rng, n, 1)[0]
    st = vgt.statics(scene, act)
    sol = solve_truss_chain(L0, L, 0.0, act)  # the joints, from member lengths alone
    mem = truss_members(scene.module, act)
    joints, total = _joint_residuals(mem.segments, st.member_forces)
    for a in range(3):
        total[_at(joints, sol.top[-1, a])] += st.plate_forces[a]
    base = [_at(joints, v) for v in sol.bottom[0]]
    free = np.setdiff1d(np.arange(len(joints)), base)
    assert len(free) == 6 * n
    # every free joint of the library's truss is a joint of the oracle's
    oracle = np.concatenate([sol.middle.reshape(-1, 3), sol.top.reshape(-1, 3)])
    assert max(np.linalg.norm(oracle - joints[j], axis=1).min() for j in free) < 1e-7
    scale = np.abs(st.member_forces).max()
    assert np.abs(total[free]).max() < 1e-9 * scale
    # the load's share is the load: force and moment about the tip
    np.testing.assert_allclose(st.plate_forces.sum(axis=0), scene.loads.tip_force, atol=1e-9)
    moment = np.cross(sol.top[-1] - sol.nodes[-1], st.plate_forces).sum(axis=0)
    np.testing.assert_allclose(moment, scene.loads.tip_moment, rtol=1e-9, atol=1e-6)
    # the base triangle, held at its joints, carries nothing; the actuators carry J^T w
    assert np.all(st.member_forces[:3] == 0)
    table = member_table(n, False)
    np.testing.assert_allclose(st.member_forces[table.kind == "actuator"].reshape(n, 3),
                               st.actuator_forces, rtol=1e-9, atol=1e-9 * scale)  # fmt: skip


def _unit_normal(g: np.ndarray) -> np.ndarray:
    nu = np.cross(g[1] - g[0], g[2] - g[0])
    return nu / np.linalg.norm(nu)


def test_member_forces_balance_the_joints_with_the_offset_links(rng):
    # s > 0: the link G_j - H_j is held normal to the middle plane (H = G + s U). At H_j the
    # bars and the link's force p_j balance; at G_j the bars, -p_j and the constraint's pull
    # through U(G): -s (dU/dG_k)^T sum_j p_j, dU/dG by central differences here
    n, s = 2, 82.0
    scene = _scene(s, n)
    act = _configs(rng, n, 1)[0]
    st = vgt.statics(scene, act)
    sol = solve_truss_chain(L0, L, s, act)
    mem = truss_members(scene.module, act)
    joints, total = _joint_residuals(mem.segments, st.member_forces)
    scale = np.abs(st.member_forces).max()
    for a in range(3):
        total[_at(joints, sol.top[-1, a])] += st.plate_forces[a]
    table = member_table(n, True)
    offsets = st.member_forces[table.kind == "offset"].reshape(n, 3)
    checked = 0
    for i in range(n):
        g, h = sol.middle[i], sol.middle_top[i]
        u = _unit_normal(g)
        p = st.link_forces[i]
        # the member forces hold the offset link's axial part; add its shear to both ends
        shear = p - (p @ u)[:, None] * u
        np.testing.assert_allclose(offsets[i], -(p @ u), rtol=1e-12)
        step = 1e-4
        for j in range(3):
            total[_at(joints, h[j])] += shear[j]
            total[_at(joints, g[j])] -= shear[j]
            pull = np.zeros(3)
            for c in range(3):
                gp, gm = g.copy(), g.copy()
                gp[j, c] += step
                gm[j, c] -= step
                du = (_unit_normal(gp) - _unit_normal(gm)) / (2 * step)
                pull[c] = -s * du @ p.sum(axis=0)
            total[_at(joints, g[j])] += pull
            checked += 2
        for a in range(3):
            checked += 1
            assert np.abs(total[_at(joints, sol.top[i, a])]).max() < 1e-9 * scale
    for i in range(n):
        for j in range(3):
            assert np.abs(total[_at(joints, sol.middle_top[i, j])]).max() < 1e-9 * scale
            assert np.abs(total[_at(joints, sol.middle[i, j])]).max() < 1e-7 * scale
    assert checked == 9 * n


@pytest.mark.parametrize("s", [82.0, 0.0])
def test_compliance_is_the_tip_motion_when_the_springs_yield(rng, s):
    # each actuator an axial spring of stiffness k yields by dl = f / k under its force
    # f = J^T w; the oracle's tip moves by the deflection C w, column by column of C
    scene = _scene(s, 3, stiffness=5.0e3)
    act = _configs(rng, 3, 1)[0]
    st = vgt.statics(scene, act)
    assert st.compliance.shape == (6, 6)
    np.testing.assert_allclose(st.compliance, st.compliance.T, rtol=1e-12, atol=0)
    k = scene.loads.actuator_stiffness
    for c in range(6):
        unit = np.eye(6)[c]
        f = vgt.statics(scene, act, force=unit[:3], moment=unit[3:]).actuator_forces
        column = _oracle_twist(s, act, f / k, 1e-2 * k / max(1.0, np.abs(f).max()))
        np.testing.assert_allclose(column, st.compliance[:, c], rtol=1e-5,
                                   atol=1e-7 * np.abs(st.compliance).max())  # fmt: skip
    twist = _oracle_twist(
        s, act, st.actuator_forces / k, 1e-2 * k / np.abs(st.actuator_forces).max()
    )
    np.testing.assert_allclose(st.deflection, twist, rtol=1e-5,
                               atol=1e-7 * np.abs(st.deflection).max())  # fmt: skip


def test_batches_are_the_configurations_one_at_a_time(rng):
    scene = _scene(82.0, 4)
    act = _configs(rng, 4, 5)
    st = vgt.statics(scene, act.reshape(5, 4, 3))
    for b in range(5):
        one = vgt.statics(scene, act[b])
        np.testing.assert_allclose(st.actuator_forces[b], one.actuator_forces, rtol=1e-12)
        np.testing.assert_allclose(st.member_forces[b], one.member_forces, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(st.compliance[b], one.compliance, rtol=1e-12)


def test_a_batch_solved_in_chunks_is_the_same(rng, monkeypatch):
    scene = _scene(82.0, 3)
    act = _configs(rng, 3, 7)
    whole = vgt.statics(scene, act)
    monkeypatch.setattr(vgt.loads, "_CHUNK", 6)  # two configurations per chunk
    parts = vgt.statics(scene, act)
    np.testing.assert_array_equal(parts.member_forces, whole.member_forces)
    np.testing.assert_array_equal(parts.link_forces, whole.link_forces)


def test_defaults_come_from_the_scene_and_arguments_override_them(rng):
    scene = _scene(82.0, 2, stiffness=None)
    act = _configs(rng, 2, 1)[0]
    st = vgt.statics(scene, act)
    np.testing.assert_allclose(st.wrench[:3], scene.loads.tip_force)
    assert st.compliance is None and st.deflection is None
    other = vgt.statics(scene, act, force=2 * scene.loads.tip_force)
    np.testing.assert_allclose(other.wrench[3:], scene.loads.tip_moment)
    # no [loads]: no load, no forces
    bare = vgt.statics(vgt.Scene(scene.module, 2), act)
    assert np.all(bare.actuator_forces == 0) and np.all(bare.member_forces == 0)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"force": [1.0, 2.0]}, "force"),
        ({"force": [1.0, np.nan, 0.0]}, "force"),
        ({"moment": [1.0, np.inf, 0.0]}, "moment"),
        ({"moment": "abc"}, "moment"),
        ({"actuators": np.full((3, 3), 560.0)}, "actuators"),
        ({"actuators": np.full((2, 2), 560.0)}, "actuators"),
        ({"actuators": np.full((2, 3), np.nan)}, "actuators"),
    ],
)
def test_bad_input_names_the_argument(kwargs, name):
    scene = _scene(82.0, 2)
    args = {"actuators": np.full((2, 3), 560.0), **kwargs}
    with pytest.raises(vgt.InputError) as err:
        vgt.statics(scene, **args)
    assert err.value.name == name


@pytest.mark.parametrize(
    ("loads", "key"),
    [
        ({"actuator_force_max": 0.0}, "loads.actuator_force_max"),
        ({"actuator_force_max": -5.0}, "loads.actuator_force_max"),
        ({"actuator_stiffness": 0}, "loads.actuator_stiffness"),
        ({"actuator_stiffness": float("inf")}, "loads.actuator_stiffness"),
        ({"tip_force": [0.0, float("nan"), 1.0]}, "loads.tip_force"),
        ({"tip_moment": [0.0, 1.0]}, "loads.tip_moment"),
        ({"tip_load": [0.0, 0.0, 1.0]}, "loads.tip_load"),
        ({"actuator_force_max": "big"}, "loads.actuator_force_max"),
    ],
)
def test_bad_loads_in_a_scene_name_the_key(loads, key):
    data = vgt.paper_example().to_dict()
    data["loads"] = loads
    with pytest.raises(vgt.SceneError) as err:
        vgt.scene.scene_from_dict(data)
    assert err.value.name == key


def test_loads_round_trip_through_the_scene_file(tmp_path):
    text = (
        "[module]\nbatten = 475.0\nlongeron = 475.0\njoint_offset = 82.0\n"
        "actuator_min = 493.0157\nactuator_max = 665.207\n[chain]\nmodules = 2\n"
        "[loads]\ntip_force = [0.0, 0.0, -2000.0]\nactuator_force_max = 5000.0\n"
    )
    path = tmp_path / "scene.toml"
    path.write_text(text)
    scene = vgt.load_scene(path)
    np.testing.assert_array_equal(scene.loads.tip_force, [0.0, 0.0, -2000.0])
    np.testing.assert_array_equal(scene.loads.tip_moment, [0.0, 0.0, 0.0])
    assert scene.loads.actuator_force_max == 5000.0 and scene.loads.actuator_stiffness is None
    assert vgt.scene.scene_from_dict(scene.to_dict()) == scene
    assert "loads" not in vgt.paper_example().to_dict()
