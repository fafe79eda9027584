"""Targets, volume estimates and the run folder of workspace maps (no cluster needed)."""

import itertools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import binomtest

import vgt
from vgt.errors import InputError, RunMismatchError
from vgt.maps import MAX_UNCONFIRMED, grid_volume, make_targets, sample_volume
from vgt.maps.engine import _ranges, batch_size
from vgt.maps.store import RunStore, canonical
from vgt.maps.targets import BLOCK

BOX = (0.0, -1.0, 2.0, 4.0, 1.0, 3.0)


def test_grid_targets_are_cell_centres_tiling_the_box():
    t = make_targets(BOX, step=0.5)
    assert t.shape == (8, 4, 2) and len(t) == 64
    np.testing.assert_allclose(t.steps, [0.5, 0.5, 0.5])
    pts = t.coords(0, len(t))
    assert np.isclose(t.cell_volume * len(t), 4.0 * 2.0 * 1.0)
    np.testing.assert_allclose(pts.min(axis=0), [0.25, -0.75, 2.25])
    np.testing.assert_allclose(pts.max(axis=0), [3.75, 0.75, 2.75])
    assert len(np.unique(pts, axis=0)) == 64
    np.testing.assert_array_equal(t.coords(10, 17), pts[10:17])


def test_grid_step_that_does_not_divide_the_box_is_shrunk():
    t = make_targets(BOX, step=(1.5, 2.0, 0.3))
    assert t.shape == (3, 1, 4)
    assert np.all(t.steps <= np.array([1.5, 2.0, 0.3]))
    np.testing.assert_allclose(t.steps * t.shape, [4.0, 2.0, 1.0])


def test_samples_are_uniform_reproducible_and_computed_from_their_index():
    t = make_targets(BOX, samples=3 * BLOCK + 11, seed=5)
    pts = t.coords(0, len(t))
    assert np.all(pts >= [0, -1, 2]) and np.all(pts < [4, 1, 3])
    for a, b in [(0, 5), (BLOCK - 3, BLOCK + 4), (2 * BLOCK + 7, 3 * BLOCK + 11)]:
        np.testing.assert_array_equal(t.coords(a, b), pts[a:b])
    np.testing.assert_allclose(pts.mean(axis=0), [2.0, 0.0, 2.5], atol=0.02)
    other = make_targets(BOX, samples=100, seed=6).coords(0, 100)
    assert not np.allclose(other, pts[:100])


@pytest.mark.parametrize(
    ("kwargs", "name", "fragment"),
    [
        ({"box": (0, 0, 0, 1, 0, 1), "step": 0.1}, "box", "empty"),
        ({"box": (0, 0, 0, -1, 1, 1), "step": 0.1}, "box", "axis x"),
        ({"box": (0, 0, 0, 1, 1), "step": 0.1}, "box", "6 numbers"),
        ({"box": (0, 0, np.nan, 1, 1, 1), "step": 0.1}, "box", "finite"),
        ({"box": BOX, "step": 0.0}, "step", "> 0"),
        ({"box": BOX, "step": -1.0}, "step", "> 0"),
        ({"box": BOX, "step": (0.1, 0.0, 0.1)}, "step", "> 0"),
        ({"box": BOX, "step": np.inf}, "step", "finite"),
        ({"box": BOX}, "step", "exactly one"),
        ({"box": BOX, "step": 0.1, "samples": 10}, "step", "exactly one"),
        ({"box": BOX, "samples": 0}, "samples", ">= 1"),
        ({"box": BOX, "samples": 2.5}, "samples", ">= 1"),
        ({"box": BOX, "samples": 10, "seed": -1}, "seed", ">= 0"),
        ({"box": (0, 0, 0, 1e4, 1e4, 1e4), "step": 1e-2}, "step", "confirm=True"),
        ({"box": BOX, "samples": MAX_UNCONFIRMED + 1}, "samples", "confirm=True"),
    ],
)
def test_bad_targets_are_typed_errors_naming_the_argument(kwargs, name, fragment):
    with pytest.raises(InputError) as err:
        make_targets(**kwargs)
    assert err.value.name == name
    assert fragment in str(err.value)


def test_a_grid_of_billions_runs_only_when_confirmed():
    t = make_targets((0, 0, 0, 1e4, 1e4, 1e4), step=5.0, confirm=True)
    assert len(t) == 2000**3
    pts = t.coords(len(t) - 2, len(t))  # computed from the index: no array of 8e9 targets
    np.testing.assert_allclose(pts[-1], [9997.5, 9997.5, 9997.5])


def test_sample_volume_interval_is_the_exact_binomial_interval():
    for k, n in [(0, 50), (7, 50), (50, 50), (1234, 10000)]:
        v = sample_volume(k, n, box_volume=8.0)
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
        assert v.value == pytest.approx(8.0 * k / n)
        assert v.low == pytest.approx(8.0 * ci.low, rel=1e-9, abs=1e-12)
        assert v.high == pytest.approx(8.0 * ci.high, rel=1e-9, abs=1e-12)


def test_grid_volume_bound_contains_a_ball_and_shrinks_with_the_step():
    widths = []
    for n in (10, 20, 40):
        h = 2.0 / n
        c = -1.0 + (np.arange(n) + 0.5) * h
        X, Y, Z = np.meshgrid(c, c, c, indexing="ij")
        inside = X**2 + Y**2 + Z**2 <= 0.8**2
        v = grid_volume(inside, h**3, 8.0)
        true = 4.0 / 3.0 * np.pi * 0.8**3
        assert v.low <= true <= v.high
        assert v.value == pytest.approx(inside.sum() * h**3)
        widths.append(v.high - v.low)
    assert widths[1] < 0.6 * widths[0] and widths[2] < 0.6 * widths[1]


def test_grid_volume_of_a_full_box_is_exact():
    v = grid_volume(np.ones((3, 4, 5), bool), 0.5, 30.0)
    assert v.value == v.low == v.high == 30.0


def test_batch_size_keeps_the_overhead_under_a_tenth():
    # 2 ms overhead, 10 us per target: at least 2000 targets per task
    b = batch_size(per_target=1e-5, overhead=2e-3, remaining=10**6, slots=2)
    assert 2e-3 / (b * 1e-5) <= 0.1
    # slow targets: small tasks, balanced over the slots
    assert batch_size(per_target=0.5, overhead=2e-3, remaining=40, slots=2) == 5
    assert batch_size(per_target=0.5, overhead=2e-3, remaining=10**6, slots=2) == 10


def test_ranges_cover_exactly_the_pending_targets():
    pending = np.zeros(30, bool)
    pending[[0, 1, 2, 5, 6, 7, 8, 9, 29]] = True
    r = list(_ranges(pending, 3))
    assert r == [(0, 3), (5, 8), (8, 10), (29, 30)]


def test_run_folder_refuses_another_run_and_a_run_without_resume(tmp_path):
    scene = vgt.paper_example()
    req = {"scene": canonical(scene), "method": "paper", "options": {}, "targets": {"n": 3}}
    RunStore(tmp_path, req).open(resume=False)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["hash"] == RunStore(tmp_path, req).hash
    with pytest.raises(RunMismatchError, match="resume"):
        RunStore(tmp_path, req).open(resume=False)
    RunStore(tmp_path, req).open(resume=True)
    other = dict(req, method="default")
    with pytest.raises(RunMismatchError) as err:
        RunStore(tmp_path, other).open(resume=True)
    assert err.value.differences == ["method"]
    moved = vgt.Scene(scene.module, 3, obstacles=(vgt.Sphere([400.0, 400.0, 401.0], 300.0),))
    with pytest.raises(RunMismatchError) as err:
        RunStore(tmp_path, dict(req, scene=canonical(moved))).open(resume=True)
    assert err.value.differences == ["scene"] and isinstance(err.value, InputError)


def test_parts_written_are_found_again_and_partial_writes_ignored(tmp_path):
    store = RunStore(tmp_path, {"x": 1})
    store.open(resume=False)
    store.write_part(2, 5, b"PAR1 whatever the worker encoded")
    (store.parts / ".tmp-part-000000000005-000000000009.parquet").write_bytes(b"half")
    store.open(resume=True)
    np.testing.assert_array_equal(store.done(10), [0, 0, 1, 1, 1, 0, 0, 0, 0, 0])
    assert not list(store.parts.glob(".tmp-*"))


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 3 * BLOCK),
    cuts=st.lists(st.floats(0, 1), min_size=1, max_size=4),
    seed=st.integers(0, 2**32),
)
def test_samples_sliced_anywhere_are_the_same_targets(n, cuts, seed):
    t = make_targets(BOX, samples=n, seed=seed)
    edges = sorted({0, n, *(int(c * n) for c in cuts)})
    whole = t.coords(0, n)
    parts = np.concatenate([t.coords(a, b) for a, b in itertools.pairwise(edges)])
    np.testing.assert_array_equal(parts, whole)


def test_a_scene_read_again_is_the_same_run_and_a_changed_one_is_not():
    from pathlib import Path

    path = Path(__file__).parents[1] / "examples" / "paper.toml"
    req = {"method": "default", "targets": {"n": 1}}

    def run_hash(scene):
        return RunStore(".", {**req, "scene": canonical(scene)}).hash

    first = vgt.load_scene(path)
    assert run_hash(first) == run_hash(vgt.load_scene(path))
    four = vgt.Scene(first.module, 4, vgt.PaperModel(weights=0.01), obstacles=first.obstacles)
    assert run_hash(first) != run_hash(four)
    nudged = first.module.with_stroke(first.module.actuator_min, first.module.actuator_max + 1e-9)
    assert run_hash(first) != run_hash(vgt.Scene(nudged, 3, obstacles=first.obstacles))
