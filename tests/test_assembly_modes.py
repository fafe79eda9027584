"""The paper's "8 solutions": every real assembly mode of one module, against a root search.

The oracle here writes the module's member-length equations itself (middle
nodes on their circles about the sides of the bottom triangle, actuator
lengths between them), from the member lengths alone, and searches their roots
with ``scipy.optimize.root`` from a grid of starts over the whole torus of
face angles. It uses nothing from ``vgt.module``.
"""

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import root

import vgt
from vgt import module as mod

BATTEN = LONGERON = 475.0


def _paper_geometry():
    return vgt.ModuleGeometry(BATTEN, LONGERON, 82.0, 400.0, 700.0)


def _middle_nodes(theta):
    """G_i = M_i + N (cos theta_i e_i + sin theta_i x), written from the member lengths."""
    r = BATTEN / (2 * math.sqrt(3))
    radius = math.sqrt(LONGERON**2 - BATTEN**2 / 4)
    corners = [
        np.array([0.0, 2 * r * math.cos(a), 2 * r * math.sin(a)])
        for a in (0, 2 * math.pi / 3, 4 * math.pi / 3)
    ]
    # side i joins the two corners other than corner i; the node swings about it
    nodes = []
    for i in range(3):
        p, q = (corners[j] for j in range(3) if j != i)
        mid = 0.5 * (p + q)
        inward = -mid / np.linalg.norm(mid)
        nodes.append(
            mid
            + radius * (math.cos(theta[i]) * inward + math.sin(theta[i]) * np.array([1.0, 0, 0]))
        )
    return nodes


def _residual(theta, lengths):
    g = _middle_nodes(theta)
    got = [np.linalg.norm(g[(k + 1) % 3] - g[k]) for k in range(3)]
    return (np.array(got) - lengths) / lengths


def _root_search(lengths, k=9):
    lengths = np.asarray(lengths, float)
    grid = np.linspace(-math.pi + 0.1, math.pi - 0.1, k)
    found = []
    for start in itertools.product(grid, grid, grid):
        sol = root(_residual, np.array(start), args=(lengths,), tol=1e-13)
        th = np.angle(np.exp(1j * sol.x))  # wrap into (-pi, pi]
        if np.abs(_residual(th, lengths)).max() > 1e-10:
            continue
        if not any(np.abs(np.angle(np.exp(1j * (th - f)))).max() < 1e-6 for f in found):
            found.append(th)
    return np.array(found).reshape(-1, 3)


def _same_vertex_frame(geom):
    # the oracle's corner 0 must be the library's vertex 1, for its angles to be comparable
    r = BATTEN / (2 * math.sqrt(3))
    assert np.allclose(geom.vertices[0], [0.0, 2 * r, 0.0])


@pytest.mark.parametrize(
    ("lengths", "count"), [((560, 600, 620), 8), ((500, 500, 500), 8), ((650, 520, 600), 4)]
)
def test_every_real_mode_matches_an_independent_root_search(lengths, count):
    geom = _paper_geometry()
    _same_vertex_frame(geom)
    oracle = _root_search(lengths)
    assert len(oracle) == count
    modes = mod.forward_all(geom, lengths, physical_only=False)
    assert len(modes.angles) == count
    for th in oracle:
        gap = np.abs(np.angle(np.exp(1j * (modes.angles - th)))).max(axis=1)
        assert gap.min() < 1e-7, np.degrees(th)
    assert modes.residual.max() <= 1e-9
    above = np.all((oracle > 0) & (oracle < math.pi), axis=1)
    assert modes.physical.sum() == above.sum() == 1
    np.testing.assert_array_equal(
        modes.physical, np.all((modes.angles > 0) & (modes.angles < math.pi), axis=1)
    )


@pytest.mark.parametrize("lengths", [(560, 600, 620), (500, 500, 500), (650, 520, 600)])
def test_physical_only_is_the_physical_subset(lengths):
    geom = _paper_geometry()
    every = mod.forward_all(geom, lengths, physical_only=False)
    physical = mod.forward_all(geom, lengths)
    assert physical.physical.all()
    np.testing.assert_allclose(physical.angles, every.angles[every.physical], atol=1e-9)
    # the assembly branch is marked in both, and is the forward solution
    fwd = mod.forward(geom, lengths).angles
    np.testing.assert_allclose(every.angles[every.assembly], fwd, atol=1e-9)
    np.testing.assert_allclose(physical.angles[physical.assembly], fwd, atol=1e-9)


def test_mirror_images_are_modes_too():
    geom = _paper_geometry()
    modes = mod.forward_all(geom, (560, 600, 620), physical_only=False)
    for th in modes.angles:
        assert np.abs(np.angle(np.exp(1j * (modes.angles + th)))).max(axis=1).min() < 1e-7


def test_every_mode_at_random_stroke_points():
    geom = _paper_geometry()
    rng = np.random.default_rng(11)
    for lengths in rng.uniform(500.0, 660.0, (3, 3)):
        oracle = _root_search(lengths, k=8)
        modes = mod.forward_all(geom, lengths, physical_only=False)
        assert len(modes.angles) == len(oracle), lengths
        for th in oracle:
            gap = np.abs(np.angle(np.exp(1j * (modes.angles - th)))).max(axis=1)
            assert gap.min() < 1e-7, (lengths, np.degrees(th))
