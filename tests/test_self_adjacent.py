"""Adjacent modules checked (issue 23): members of neighbouring modules that share no joint.

Judged by the truss oracle's members (member lengths alone, :mod:`tests.support.truss_oracle`)
and the numpy segment distances of :mod:`tests.support.self_oracle`; the oracle's
joints are its members' end points merged where they coincide, so "sharing a joint" is
decided from the oracle's own geometry, not from the library's member table.
"""

from __future__ import annotations

import numpy as np
import pytest

from vgt.kernels.self_clearance import self_minimum as kernel_minimum
from vgt.planning.physical.check import check_configuration
from vgt.truss import member_table

from tests.support.self_oracle import self_minimum as oracle_minimum
from tests.support.truss_oracle import solve_truss_chain
from tests.test_self_clearance import _curled, _scene
from tests.test_self_rows import _helix, _oracle_tip


def _oracle_joints(scene, act):
    """The truss oracle's members as joints (merged end points), ends (m, 2) and modules."""
    g = scene.module
    members = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act).members()
    module = np.where([k == "bottom_batten" for k in members.kinds], -1, members.modules)
    ends_xyz = members.segments.reshape(-1, 3)
    key = np.round(ends_xyz / (1e-7 * g.batten)).astype(np.int64)
    _, index, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return ends_xyz[index], inverse.reshape(-1, 2), module


def _configurations(scene, rng, count):
    g = scene.module
    out = [rng.uniform(g.actuator_min, g.actuator_max, (scene.n_modules, 3)) for _ in range(count)]
    corners = np.where(rng.uniform(size=(count, scene.n_modules, 3)) < 0.5, g.actuator_min,
                       g.actuator_max)  # fmt: skip
    out += list(corners)
    out += [_curled(scene, 0.95), _helix(scene, 0.9, 0.3)]
    return out


@pytest.mark.parametrize("n", [1, 2, 5])
def test_adjacent_pairs_are_the_oracle_ones(n):
    """The kernel's ``gap=1`` minimum (the check's) equals the oracle's, stroke corners included."""
    sc = _scene(n, member_radius=5.0)
    rng = np.random.default_rng(n)
    seen = 0
    for act in _configurations(sc, rng, 6):
        chk = check_configuration(sc, np.zeros(3), act, check_tip=False)
        points, ends, module = _oracle_joints(sc, act)
        want, _ = oracle_minimum(points, ends, module, 5.0, gap=1)
        assert np.isfinite(want)
        assert chk.min_adjacent_clearance == pytest.approx(want, abs=1e-6)
        a, b = chk.adjacent_pair
        table = member_table(n, sc.module.joint_offset > 0)
        la, lb = list(table.label).index(a), list(table.label).index(b)
        assert abs(int(table.module[la]) - int(table.module[lb])) == 1
        assert not set(table.ends[la]) & set(table.ends[lb])  # they share no joint
        # the self pairs (two or more apart) are measured as before
        own, _ = oracle_minimum(points, ends, module, 5.0)
        if np.isfinite(own):
            assert chk.min_self_clearance == pytest.approx(own, abs=1e-6)
        seen += 1
    assert seen >= 14


def test_gap_two_is_the_default_and_other_gaps_are_refused():
    sc = _scene(6, member_radius=5.0)
    act = _curled(sc, 0.9)
    chk = check_configuration(sc, np.zeros(3), act, check_tip=False)
    table = member_table(6, True)
    from vgt.chain import chain_fk
    from vgt.jacobians import joint_points

    kin = chain_fk(sc.module, act)
    points = np.ascontiguousarray(joint_points(sc.module, kin), dtype=float)
    ends = np.ascontiguousarray(table.ends, dtype=np.int64)
    module = np.ascontiguousarray(table.module, dtype=np.int64)
    assert kernel_minimum(points, ends, module, 5.0) == kernel_minimum(points, ends, module, 5.0, 2)
    assert kernel_minimum(points, ends, module, 5.0)[0] == chk.min_self_clearance
    assert kernel_minimum(points, ends, module, 5.0, 1)[0] == chk.min_adjacent_clearance
    for bad in (0, 3, -1):
        with pytest.raises(ValueError, match=f"gap: expected 1 or 2, got {bad}"):
            kernel_minimum(points, ends, module, 5.0, bad)


def test_the_check_judges_adjacent_modules_against_the_clearance():
    """Adjacent members closer than ``clearance`` fail the check; the amount is the oracle's."""
    g = _scene(4).module
    act = np.full((4, 3), g.actuator_min)
    act[1] = [g.actuator_max, g.actuator_min, g.actuator_min]  # a bent module
    points, ends, module = _oracle_joints(_scene(4), act)
    near = oracle_minimum(points, ends, module, 5.0, gap=1)[0]
    assert 0.0 < near < g.batten  # in every configuration: the modules' own geometry
    strict = _scene(4, member_radius=5.0, clearance=near + 10.0, self_clearance=1.0)
    tip = _oracle_tip(strict, act)
    chk = check_configuration(strict, tip, act)
    names = [name for name, _ in chk.violations]
    assert len(names) == 1 and names[0].startswith("adjacent-module clearance of ")
    assert chk.violations[0][1] == pytest.approx(10.0, abs=1e-6)
    assert chk.max_violation == pytest.approx(10.0, abs=1e-6)
    a, b = chk.adjacent_pair
    assert names[0] == f"adjacent-module clearance of {a} to {b}"
    loose = _scene(4, member_radius=5.0, clearance=near - 10.0)
    assert not check_configuration(loose, tip, act).violations


@pytest.mark.parametrize("n, bend, turn", [(16, 0.87, 0.0), (21, 0.95, 0.02)])
def test_curled_plans_keep_adjacent_modules_far_apart(n, bend, turn):
    """The planner has no adjacent rows: where it passes near itself they are far from active.

    The margin (docs/conventions.md): adjacent members stay over 300 apart while
    ``self_clearance`` is 20-30.
    """
    import vgt

    sc = _scene(n, member_radius=5.0, self_clearance=30.0)
    witness = _curled(sc, bend) if turn == 0.0 else _helix(sc, bend, turn)
    target = _oracle_tip(sc, witness)
    res = vgt.plan(sc, target)
    assert res.success, res.message
    points, ends, module = _oracle_joints(sc, np.asarray(res.actuators))
    near = oracle_minimum(points, ends, module, 5.0, gap=1)[0]
    assert near > 300.0 > 5 * sc.planner.required_self_clearance
