"""The physical check (one path, on the compiled core) against numpy and independent oracles.

:func:`~vgt.planning.physical.check.check_configuration` measures through
the compiled core's kernels (``chain_fk``, ``world_joints``,
``member_clearances``); the oracle is the former numpy check rebuilt on the
numpy oracles of tests/support (:mod:`tests.support.check_oracle`: its own
kinematics, joints and distances). On seeded random scenes of mixed
obstacles (:func:`tests.support.physical_oracle.random_case`) and
configurations that hold or break each constraint (tip, stroke, clearance,
hard end-plate normal), the two must agree on every field; configurations
that cannot be assembled must raise the kinematics' own error. The
clearances, tip, stroke margin and normal are also compared with the
brute-force truss oracle (:func:`~tests.support.physical_oracle.independent_check`).
"""

from __future__ import annotations

import collections
import dataclasses

import numpy as np
import pytest

import vgt
from vgt.distance import pack_obstacles
from vgt.errors import AssemblyError, InputError
from vgt.obstacles import Sphere
from vgt.planning.physical.check import check_configuration, check_state
from vgt.scene import PlannerOptions, Scene

from tests.support import distance_oracle
from tests.support.check_oracle import check_reference
from tests.support.physical_oracle import SAMPLES, independent_check, random_case

N_SCENES = 16
ARRAYS = ("actuators", "nodes", "tip", "actuator_margin", "member_clearance")
ARRAYS += ("obstacle_clearance", "normal")
LENGTHS = ("tip_error", "stroke_margin", "min_clearance", "required_clearance")
LENGTHS += ("min_self_clearance", "required_self_clearance", "min_adjacent_clearance")


@pytest.fixture(scope="module")
def cases():
    rng = np.random.default_rng(20240610)
    return [random_case(rng) for _ in range(N_SCENES)]


def _configurations(case, rng):
    """``(actuators, target, check_tip)`` rows of one scene: feasible, and breaking each check."""
    geom, n = case.scene.module, case.scene.n_modules
    lo, hi = geom.actuator_min, geom.actuator_max
    rows = [(case.witness, case.target, True), (case.scene.start_actuators, case.target, False)]
    for _ in range(8):  # in the stroke: clearance and normal break at random
        act = rng.uniform(lo, hi, (n, 3))
        tip = vgt.chain.chain_fk(geom, act).tip
        near = tip + rng.normal(scale=rng.choice([1e-8, 1e-3, 10.0]), size=3)
        rows.append((act, near, True))
    for _ in range(3):  # one actuator out of its stroke, still assemblable
        act = rng.uniform(lo, hi, (n, 3))
        i, k = int(rng.integers(n)), int(rng.integers(3))
        act[i, k] = (
            hi + rng.uniform(0.5, 30.0) if rng.uniform() < 0.5 else lo - rng.uniform(0.5, 30)
        )
        rows.append((act, case.target, bool(rng.uniform() < 0.5)))
    return rows


def _angle_tolerance(deg: float, cos_err: float = 1e-13) -> float:
    """Degrees an angle ``arccos c`` can move when ``c`` moves by ``cos_err`` (rounding)."""
    rad = np.radians(deg)
    return float(np.degrees(min(np.sqrt(2 * cos_err), cos_err / max(np.sin(rad), 1e-300))))


# the two kinematics (C, numpy) each stop Newton at a 1e-12 relative length residual
TOL = 1e-10


def _assert_same_check(got, want):
    """Every field of two PhysicalChecks equal to the solvers' accuracy (names exactly)."""
    assert want is not None
    scale = max(1.0, float(np.abs(want.nodes).max()))  # the length scale of the configuration
    for name in ARRAYS:
        a, b = getattr(got, name), getattr(want, name)
        assert a.shape == b.shape and a.dtype == b.dtype, name
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL * scale, err_msg=name)
    for name in LENGTHS:
        a, b = getattr(got, name), getattr(want, name)
        assert type(a) is type(b), name
        assert a == b or abs(a - b) <= TOL * scale, (name, a, b)
    assert got.member_labels == want.member_labels
    nerr = want.normal_error_deg
    if np.isnan(nerr):
        assert np.isnan(got.normal_error_deg)
    else:
        assert abs(got.normal_error_deg - nerr) <= 1e-9 + _angle_tolerance(nerr, 1e-10)
    assert [v[0] for v in got.violations] == [v[0] for v in want.violations]
    for (name, a), (_, b) in zip(got.violations, want.violations, strict=True):
        tol = 1e-9 + _angle_tolerance(nerr, 1e-10) if name == "end-plate normal" else TOL * scale
        assert type(a) is type(b) and abs(a - b) <= tol, (name, a, b)


def test_check_equals_the_oracle_on_random_scenes(cases):
    rng = np.random.default_rng(7)
    seen = collections.Counter()
    for case in cases:
        for act, target, check_tip in _configurations(case, rng):
            got = check_configuration(case.scene, target, act, check_tip=check_tip)
            want = check_reference(case.scene, target, act, check_tip=check_tip)
            _assert_same_check(got, want)
            seen.update(v[0].split(" ")[0] for v in want.violations)
            seen["none"] += not want.violations
    for kind in ("tip", "stroke", "clearance", "end-plate", "none"):
        assert seen[kind] >= 3, seen


def test_check_equals_the_oracle_without_obstacles(rng):
    geom = vgt.paper_example().module
    for n in (1, 3, 7):
        scene = Scene(geom, n, planner=PlannerOptions(normal=np.array([0.0, 0.6, 0.8])))
        act = rng.uniform(geom.actuator_min, geom.actuator_max, (n, 3))
        target = rng.normal(scale=500.0, size=3)
        got = check_configuration(scene, target, act)
        assert np.all(got.member_clearance == np.inf) and got.obstacle_clearance.shape == (0,)
        assert got.min_clearance == np.inf
        _assert_same_check(got, check_reference(scene, target, act))


class _Blob(Sphere):
    """A sphere measured by its own kernels (the oracle's): the check's uncompiled distances."""

    point_kernel = staticmethod(distance_oracle.sphere_point)
    segment_kernel = staticmethod(distance_oracle.sphere_segment)


def test_shapes_without_a_compiled_distance_are_checked_by_their_own(cases):
    case = cases[3]
    spheres = [ob for ob in case.scene.obstacles if isinstance(ob, Sphere)] or [
        Sphere(case.target * 0.5, 100.0)
    ]
    blobs = [_Blob(ob.center, ob.radius) for ob in spheres]
    plain = dataclasses.replace(case.scene, obstacles=tuple(spheres))
    own = dataclasses.replace(case.scene, obstacles=tuple(blobs))
    assert pack_obstacles(own.obstacles) is None
    for act in (case.witness, case.scene.start_actuators):
        want = check_state(plain, case.target, act)
        got = check_state(own, case.target, act)
        np.testing.assert_allclose(got.clearance, want.clearance, rtol=0, atol=1e-9)
        assert got.worst_pair == want.worst_pair and got.min_clearance == pytest.approx(
            want.min_clearance, abs=1e-9
        )
        _assert_same_check(
            check_configuration(own, case.target, act), check_reference(own, case.target, act)
        )


def test_configurations_far_outside_the_stroke_assemble_or_raise_the_kinematics_error(cases):
    """Far outside the stroke: both kinematics assemble (and agree), or the check raises."""
    rng = np.random.default_rng(3)
    scene = cases[0].scene
    geom, n = scene.module, scene.n_modules
    outcome = collections.Counter()
    for _ in range(30):
        act = rng.uniform(geom.actuator_min, geom.actuator_max, (n, 3))
        act[int(rng.integers(n))] = rng.uniform(0.2, 1.9, 3) * geom.batten
        want = check_reference(scene, cases[0].target, act)
        try:
            vgt.chain.chain_fk(geom, act)
        except AssemblyError as err:
            assert want is None
            with pytest.raises(AssemblyError) as got:
                check_configuration(scene, cases[0].target, act)
            assert str(got.value) == str(err) and got.value.module == err.module
            np.testing.assert_array_equal(got.value.lengths, err.lengths)
            outcome["error"] += 1
            continue
        _assert_same_check(check_configuration(scene, cases[0].target, act), want)
        outcome["assembled"] += 1
    assert outcome["error"] >= 3 and outcome["assembled"] >= 3, outcome


@pytest.mark.parametrize(
    ("bad", "error"),
    [
        ([100.0, 100.0, 1000.0], AssemblyError),  # breaks the triangle inequality
        ([-5.0, 600.0, 600.0], AssemblyError),
        ([0.0, 600.0, 600.0], AssemblyError),
        ([np.nan, 600.0, 600.0], InputError),  # the kernels must not run on these
        ([np.inf, 600.0, 600.0], InputError),
    ],
)
def test_unassemblable_module_raises_the_kinematics_error(cases, bad, error):
    scene = cases[1].scene
    geom, n = scene.module, scene.n_modules
    act = np.full((n, 3), 0.5 * (geom.actuator_min + geom.actuator_max))
    act[n - 1] = bad
    with pytest.raises(error) as want:
        vgt.chain.chain_fk(geom, act)
    with pytest.raises(error) as got:
        check_configuration(scene, cases[1].target, act)
    assert str(got.value) == str(want.value)
    if error is AssemblyError:
        assert got.value.module == want.value.module == n - 1


def test_compiled_check_is_frozen_and_owns_its_labels(cases):
    case = cases[2]
    chk = check_configuration(case.scene, case.target, case.witness)
    with pytest.raises(dataclasses.FrozenInstanceError):
        chk.min_clearance = 0.0  # type: ignore[misc]
    chk.member_labels.clear()  # the labels are cached per chain size: a copy goes out
    again = check_configuration(case.scene, case.target, case.witness)
    assert (
        again.member_labels == check_reference(case.scene, case.target, case.witness).member_labels
    )


def test_compiled_check_agrees_with_the_independent_oracle(cases):
    """Clearance, tip, stroke and normal against a truss solved from member lengths alone."""
    rng = np.random.default_rng(11)
    polished = 0
    for case in cases[:10]:
        opts = case.scene.planner
        for act, target, _ in _configurations(case, rng)[:4]:
            chk = check_configuration(case.scene, target, act)
            ora = independent_check(case.scene, target, act)
            assert ora.n_members == len(chk.member_labels)
            assert abs(chk.tip_error - ora.tip_error) <= 1e-8
            assert chk.stroke_margin == ora.stroke_margin
            np.testing.assert_allclose(chk.normal, ora.normal, atol=1e-9)
            # the oracle polishes every segment within 1e-3 of its floor; others keep
            # a sampled minimum, an upper bound at most half a sample step too high
            if ora.min_clearance <= opts.clearance + 1e-3:
                assert abs(chk.min_clearance - ora.min_clearance) <= 1e-6
                polished += 1
            else:
                seg = vgt.truss.truss_members(case.scene.module, act).segments
                longest = float(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=-1).max())
                step = 0.5 * longest / (SAMPLES - 1)
                assert -1e-6 <= ora.min_clearance - chk.min_clearance <= step
    assert polished >= 5


def test_check_state_rejects_a_bad_target_and_packing(cases):
    scene, target = cases[0].scene, cases[0].target
    kinds, params = pack_obstacles(scene.obstacles)
    act = scene.start_actuators
    with pytest.raises(InputError, match="target"):
        check_state(scene, target[:2], act)
    with pytest.raises(ValueError, match="params"):
        check_state(scene, target, act, packed=(kinds, params[:, :7].copy()))
