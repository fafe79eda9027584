"""The forward map's witnesses and a map's warm starts (``reuse``), in this process.

Witnesses are checked by the truss oracle (tests/support): its own kinematics,
brute-force member distances to the sphere and between members of modules two
or more apart. Warm-started rows against single ``vgt.plan`` calls.
"""

import numpy as np
import pytest

import vgt
from vgt.errors import InputError
from vgt.maps.forward import forward_covered, forward_map
from vgt.maps.targets import make_targets
from vgt.maps.tasks import START_LABELS, column_names, plan_range
from vgt.planning.physical.check import check_configuration

from tests.support.physical_oracle import independent_check
from tests.support.self_oracle import self_minimum
from tests.support.truss_oracle import solve_truss_chain

SCENE = vgt.paper_example()
NEAR = (2300.0, -250.0, -250.0, 2550.0, 250.0, 250.0)  # mostly reachable
TOL = 1e-6 * SCENE.module.batten


def oracle_self_clearance(scene, act) -> float:
    g = scene.module
    members = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act).members()
    seg = members.segments
    module = np.where(np.array(members.kinds) == "bottom_batten", 0, members.modules + 1)
    ends = np.arange(2 * len(seg)).reshape(-1, 2)
    return self_minimum(seg.reshape(-1, 3), ends, module, scene.planner.member_radius)[0]


@pytest.mark.parametrize("kind", ["grid", "samples"])
def test_forward_witnesses_pass_the_truss_oracle_and_lie_in_their_cells(kind):
    targets = make_targets(NEAR, step=125.0) if kind == "grid" else make_targets(NEAR, samples=40)
    fm = forward_map(SCENE, targets, 3000, seed=2)
    assert fm.n_cells >= 5 and fm.n_samples == 3000
    assert fm.n_checked >= fm.n_cells and fm.n_in_box <= fm.n_screened <= 3000
    assert len(set(fm.cells.tolist())) == fm.n_cells  # one witness per cell
    g = SCENE.module
    lo, hi = np.array(NEAR[:3]), np.array(NEAR[3:])
    steps = (hi - lo) / np.array(fm.shape)
    for act, tip, cell in zip(fm.actuators, fm.tips, fm.cells, strict=True):
        sol = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act)
        np.testing.assert_allclose(sol.nodes[-1], tip, atol=1e-6)
        assert independent_check(SCENE, tip, act).passes(SCENE)  # tip, sphere, stroke
        assert oracle_self_clearance(SCENE, act) >= SCENE.planner.required_self_clearance - 1e-6
        ijk = np.unravel_index(cell, fm.shape)
        assert np.all(tip >= lo + np.array(ijk) * steps - 1e-9)
        assert np.all(tip <= lo + (np.array(ijk) + 1) * steps + 1e-9)
    assert forward_covered(fm, fm.tips).all()
    assert not forward_covered(fm, [[0.0, 0.0, 0.0]]).any()  # outside the box


def test_a_forward_map_refuses_what_the_sphere_blocks():
    # a sphere swallowing the box: no clear witness can have its tip in it
    blocked = vgt.Scene(
        SCENE.module,
        3,
        obstacles=(vgt.Sphere(center=(2425.0, 0.0, 0.0), radius=600.0),),
    )
    fm = forward_map(blocked, make_targets(NEAR, step=125.0), 2000, seed=0)
    assert fm.n_cells == 0 and fm.n_in_box == 0


def test_reuse_never_loses_a_single_plans_success_and_its_successes_pass_the_check():
    # a short iteration budget makes single plans refuse some reachable targets (a
    # bounded search, "not a proof"): warm starts from neighbours reach some of them
    targets = make_targets(NEAR, samples=30, seed=1)
    opts = {"max_iter": 4}
    fm = forward_map(SCENE, targets, 5000, seed=1)
    rows, _ = plan_range(SCENE, targets, 0, targets.n, "default", opts, TOL, fm)
    assert list(rows) == column_names(3, reuse=True)
    assert set(rows["start"]) <= set(START_LABELS)
    pts = targets.coords(0, targets.n)
    gained = 0
    for j, t in enumerate(pts):
        one = vgt.plan(SCENE, t, **opts)
        if one.success:  # the row is the single plan itself
            assert rows["success"][j] and rows["start"][j] == ""
            np.testing.assert_allclose(
                [rows["tip_x"][j], rows["tip_y"][j], rows["tip_z"][j]], one.tip, atol=1e-9
            )
        elif rows["start"][j] in ("", "single"):  # no warm plan answered: the single one did
            assert rows["status"][j] == one.status and not rows["success"][j]
        else:
            assert rows["success"][j] and rows["start"][j] in ("forward", "neighbour")
            gained += 1
        if rows["success"][j]:
            act = np.array([[rows[f"l{i}_{k}"][j] for k in (1, 2, 3)] for i in (1, 2, 3)])
            assert not check_configuration(SCENE, t, act).violations
            assert independent_check(SCENE, t, act).passes(SCENE)
    assert gained >= 1


def test_reuse_without_near_witnesses_is_the_single_plan_row_by_row():
    targets = make_targets(NEAR, samples=6, seed=3)
    empty = forward_map(SCENE, targets, 0)
    assert empty.n_cells == 0
    rows, _ = plan_range(SCENE, targets, 0, targets.n, "default", {}, TOL)
    again, _ = plan_range(SCENE, targets, 0, targets.n, "default", {}, TOL, empty)
    for name in column_names(3):
        if name != "solve_time":
            np.testing.assert_array_equal(rows[name], again[name])


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"reuse": "yes"}, "reuse"),
        ({"reuse": 1}, "reuse"),
        ({"reuse": True, "forward_samples": -1}, "forward_samples"),
        ({"reuse": True, "forward_samples": 2.5}, "forward_samples"),
        ({"reuse": True, "method": "paper"}, "reuse"),
    ],
)
def test_bad_reuse_options_are_typed_errors_naming_the_value(kwargs, name):
    from vgt.maps import workspace

    with pytest.raises(InputError) as err:
        workspace(SCENE, NEAR, samples=4, **kwargs)
    assert err.value.name == name
    assert str(kwargs.get(name, kwargs.get("reuse"))) in str(err.value)


@pytest.mark.parametrize(("samples", "seed"), [(-1, 0), (True, 0), (10, -2)])
def test_bad_forward_map_options(samples, seed):
    with pytest.raises(InputError):
        forward_map(SCENE, make_targets(NEAR, samples=4), samples, seed)
