"""Proofs that the end plate at the target meets an obstacle in every orientation.

``bounds.target_blocked`` (one obstacle: Lipschitz at the batten midpoints, and
a ball inside the obstacle) and the enclosure flood fill's batten test (a
cage smaller than the end plate). Oracle: end plates in many random
orientations centred at the target, their battens measured by the brute-force
signed distance of ``tests/support/physical_oracle.py`` (no vgt distance code);
and, at the edge of the sphere proof, the plate that clears the sphere.
"""

import numpy as np
import pytest

import vgt
from vgt.planning.physical.bounds import target_blocked
from vgt.planning.physical.enclosure import enclosure_proof
from vgt.scene import PaperModel, PlannerOptions, Scene

from tests.support.physical_oracle import cage_walls, random_rotation, segment_sdf_bruteforce


def plates(target, r, rotations):
    """Battens (m * 3, 2, 3) of the end plates centred at ``target`` in ``rotations`` (m, 3, 3)."""
    ang = 2.0 * np.pi / 3.0 * np.arange(3)
    local = r * np.stack([np.zeros(3), np.cos(ang), np.sin(ang)], axis=1)  # plate in the yz plane
    verts = target + np.einsum("mij,kj->mki", rotations, local)  # (m, 3, 3)
    return np.stack([verts, np.roll(verts, -1, axis=1)], axis=2).reshape(-1, 2, 3)


def every_plate_meets(scene, target, count=400, seed=0):
    """Whether each of ``count`` random end plates at ``target`` has a batten within ``need``."""
    rng = np.random.default_rng(seed)
    rot = np.array([random_rotation(rng) for _ in range(count)])
    segs = plates(np.asarray(target, float), scene.module.batten / np.sqrt(3.0), rot)
    need = scene.planner.clearance + scene.planner.member_radius
    near = np.full(len(segs), np.inf)
    for ob in scene.obstacles:
        near = np.minimum(near, segment_sdf_bruteforce(ob, segs))
    return bool(np.all(near.reshape(count, 3).min(axis=1) < need))


def one(ob, clearance=5.0, radius=5.0):
    paper = vgt.paper_example()
    return Scene(
        paper.module,
        3,
        paper=paper.paper,
        planner=PlannerOptions(clearance=clearance, member_radius=radius),
        obstacles=(ob,),
    )


R = 475.0 / np.sqrt(3.0)


@pytest.mark.parametrize(
    "ob",
    [
        vgt.Sphere([1500.0, 0.0, 0.0], 300.0),
        vgt.Capsule([1500.0, -400.0, 0.0], [1500.0, 400.0, 0.0], 250.0),
        vgt.Box(
            [1500.0, 0.0, 0.0], [260.0, 400.0, 300.0], random_rotation(np.random.default_rng(3))
        ),
    ],
    ids=["sphere", "capsule", "box"],
)
def test_refused_plates_meet_the_obstacle_in_every_orientation(ob):
    scene = one(ob)
    rng = np.random.default_rng(4)
    refused = 0
    for _ in range(60):
        target = np.array([1500.0, 0.0, 0.0]) + rng.uniform(-350.0, 350.0, 3)
        if target_blocked(scene, target) is not None:
            refused += 1
            assert every_plate_meets(scene, target, count=150)
    assert refused >= 5


def test_the_sphere_proof_is_exact():
    # centred delta from the centre: refused iff delta^2 + r^2 / 4 < (R + need)^2
    scene = one(vgt.Sphere([1500.0, 0.0, 0.0], 300.0))
    edge = np.sqrt(310.0**2 - R**2 / 4.0)  # about 278, 22 inside the sphere
    u = np.array([0.0, 0.6, 0.8])
    inside = np.array([1500.0, 0.0, 0.0]) + (edge - 0.5) * u
    outside = np.array([1500.0, 0.0, 0.0]) + (edge + 0.5) * u
    assert target_blocked(scene, inside) is not None and every_plate_meets(scene, inside)
    assert target_blocked(scene, outside) is None
    # the plate normal to the centre's direction clears the sphere there
    e2 = np.cross(u, [1.0, 0.0, 0.0])
    e2 /= np.linalg.norm(e2)
    normal_to = np.column_stack([u, e2, np.cross(u, e2)])  # plates() puts the normal on column 0
    segs = plates(outside, R, normal_to[None])
    assert segment_sdf_bruteforce(scene.obstacles[0], segs).min() >= 10.0


def test_beyond_the_old_bound():
    # the old test needed the target 274 - 10 deep; now about 22 deep suffices
    scene = one(vgt.Sphere([1500.0, 0.0, 0.0], 300.0))
    target = np.array([1500.0, 0.0, 0.0]) + 270.0 * np.array([0.0, 0.0, 1.0])
    msg = target_blocked(scene, target)
    assert msg is not None and "every orientation" in msg and "proved" in msg


def caged(inner, seed=1):
    base = vgt.paper_example().module
    act = np.full((4, 3), 0.5 * (base.actuator_min + base.actuator_max))
    target = vgt.chain.chain_fk(base, act).tip
    walls = cage_walls(target, inner, 30.0, random_rotation(np.random.default_rng(seed)))
    planner = PlannerOptions(clearance=5.0, member_radius=5.0)
    scene = Scene(
        base, 4, paper=PaperModel(weights=np.float64(0.01)), planner=planner, obstacles=tuple(walls)
    )
    return scene, target


@pytest.mark.parametrize("inner", [100.0, 150.0])
def test_a_cage_smaller_than_the_plate_is_proved(inner):
    scene, target = caged(inner)
    msg = enclosure_proof(scene, target)
    assert msg is not None and "cut every end plate" in msg and "proved" in msg
    assert every_plate_meets(scene, target, count=200)
    res = vgt.plan(scene, target)
    assert res.status == "unreachable" and res.diagnostics["planner"] == "proof"


@pytest.mark.parametrize("inner", [180.0, 230.0])
def test_a_cage_whose_walls_the_plate_sticks_through_is_proved(inner):
    # the plate's circle (274) reaches beyond the walls' outside along the axes, so a
    # vertex can lie outside the cage: but then a batten crosses a wall to its midpoint
    scene, target = caged(inner)
    msg = enclosure_proof(scene, target)
    assert msg is not None and "enclose every end plate" in msg and "proved" in msg


def test_a_cage_the_plate_fits_is_not_cut():
    # inner half side 450: the plate fits inside, so only the enclosure (path) proof applies
    scene, target = caged(450.0)
    assert not every_plate_meets(scene, target, count=200)
    msg = enclosure_proof(scene, target)
    assert msg is not None and "it is enclosed" in msg


@pytest.mark.parametrize("family", ["a", "b", "c"])
def test_no_proof_refuses_a_hard_scene_with_a_witness(family):
    # narrow passages, targets behind obstacles, crowded scenes: each has a valid plan
    from vgt.planning.physical.structured import _named_proof

    from benchmarks.bench_hard_scenes import make_cases

    for case in make_cases(family, 40, 0):
        assert case.witness is not None
        assert _named_proof(case.scene, case.target) is None
