from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import vgt
from vgt.scene import scene_from_dict, scene_to_dict

EXAMPLES = Path(__file__).parent.parent / "examples"


def base():
    return {
        "module": {
            "batten": 475.0,
            "longeron": 475.0,
            "joint_offset": 82.0,
            "actuator_min": 493.0,
            "actuator_max": 665.0,
        },
        "chain": {"modules": 3},
    }


def test_paper_toml_is_the_builtin_example():
    a, b = vgt.load_scene(EXAMPLES / "paper.toml"), vgt.paper_example()
    for f in ("batten", "longeron", "joint_offset", "actuator_min", "actuator_max"):
        assert getattr(a.module, f) == pytest.approx(getattr(b.module, f), abs=1e-12)
    assert a.n_modules == b.n_modules
    assert a.paper.rod_min == b.paper.rod_min and np.all(a.paper.weights == b.paper.weights)
    assert len(a.obstacles) == 1
    np.testing.assert_array_equal(a.obstacles[0].center, b.obstacles[0].center)


def test_full_format_parses():
    s = vgt.load_scene(EXAMPLES / "obstacles.toml")
    assert [o.kind for o in s.obstacles] == ["sphere", "capsule", "box"]
    assert s.planner.clearance == 20.0 and s.motion.max_jerk == 200.0
    np.testing.assert_allclose(s.start_actuators, 0.5 * (493.0157 + 665.2070))


@pytest.mark.parametrize(
    ("patch", "key"),
    [
        (lambda d: d["module"].pop("batten"), "module.batten"),
        (lambda d: d["module"].update(colour=1), "module.colour"),
        (lambda d: d.update(extra={}), "extra"),
        (lambda d: d["chain"].update(modules=0), "chain.modules"),
        (lambda d: d.update(paper={"rod_min": 900.0, "rod_max": 850.0}), "paper.rod_min"),
        (lambda d: d.update(paper={"weights": [0.1, 0.2]}), "paper.weights"),
        (
            lambda d: d.update(obstacles=[{"type": "sphere", "center": [0, 0, 0], "radius": -1.0}]),
            "obstacles[0].radius",
        ),
        (lambda d: d.update(obstacles=[{"type": "cone"}]), "obstacles[0].type"),
        (
            lambda d: d.update(
                obstacles=[{"type": "box", "center": [0, 0, 0], "half_extents": [1, 1, 0]}]
            ),
            "obstacles[0].half_extents",
        ),
        (
            lambda d: d.update(
                obstacles=[
                    {
                        "type": "box",
                        "center": [0, 0, 0],
                        "half_extents": [1, 1, 1],
                        "rotation": [[2, 0, 0], [0, 1, 0], [0, 0, 1]],
                    }
                ]
            ),
            "obstacles[0].rotation",
        ),
        (
            lambda d: d.update(obstacles=[{"type": "capsule", "a": [0, 0, 0], "radius": 1.0}]),
            "obstacles[0].b",
        ),
        (lambda d: d.update(planner={"start": [[500, 500, 500]]}), "planner.start"),
        (lambda d: d.update(planner={"clearance": -1.0}), "planner.clearance"),
        (lambda d: d.update(motion={"max_velocity": 0.0}), "motion.max_velocity"),
        (lambda d: d["module"].update(longeron=100.0), "module.longeron"),
        (lambda d: d["module"].update(actuator_min=700.0), "module.actuator_min"),
    ],
)
def test_bad_scene_names_the_key(patch, key):
    d = base()
    patch(d)
    with pytest.raises(vgt.SceneError) as info:
        scene_from_dict(d)
    assert info.value.name == key
    assert key in str(info.value)


def test_bad_toml_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[module\nbatten = 1")
    with pytest.raises(vgt.SceneError, match="invalid TOML"):
        vgt.load_scene(p)
    with pytest.raises(vgt.SceneError, match="cannot read"):
        vgt.load_scene(tmp_path / "missing.toml")


def test_scenes_compare_and_hash_by_value():
    a, b = vgt.paper_example(), vgt.paper_example()
    assert a == b and hash(a) == hash(b)
    moved = replace(a, obstacles=(vgt.Sphere([400.0, 400.0, 401.0], 300.0),))
    assert moved != a
    start = replace(a.planner, start=a.start_actuators)
    assert replace(a, planner=start) == replace(
        b, planner=replace(b.planner, start=b.start_actuators)
    )
    assert replace(a, planner=start) != a


def test_scene_with_more_modules_than_the_paper_builds():
    # the default weight (0.01) is one number for every module, whatever their count
    scene = vgt.Scene(vgt.paper_example().module, 5)
    np.testing.assert_array_equal(scene.paper.weights, np.full(5, 0.01))
    assert scene.start_actuators.shape == (5, 3)


@pytest.mark.parametrize("path", [EXAMPLES / "obstacles.toml", EXAMPLES / "paper.toml"])
def test_scene_dict_round_trip(path):
    scene = vgt.load_scene(path)
    again = scene_from_dict(scene_to_dict(scene))
    assert again == scene and again.to_dict() == scene.to_dict()
