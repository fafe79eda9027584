"""The chain kernels' entry points reject mismatched arguments, naming them, before any loop.

The cores read without bounds checks, so a wrong shape or an index outside
the joints must stop at the ``def`` with a ``ValueError`` naming the argument.
"""

from __future__ import annotations

import numpy as np
import pytest

from vgt.kernels import chain_terms, clearance

from tests.support.physical_oracle import random_case
from tests.support.stepwise_sqp import SteppedChainModel


@pytest.fixture(scope="module")
def point():
    case = random_case(np.random.default_rng(3), n_modules=4)
    model = SteppedChainModel(case.scene)
    pt = model.evaluate(case.witness.ravel(), 0.0, 1e12)
    return model, pt


def _rates(model, pt):
    return (pt.nodes, pt.parent, pt.w_pos, pt.w_rot, pt.dg, pt.dh, model.level, model.local)


def test_point_jacobians_checks_shapes_and_indices(point):
    model, pt = point
    nodes, parent, w_pos, w_rot, dg, dh, level, local = _rates(model, pt)
    idx = np.array([0, 5, len(pt.points) - 1], dtype=np.int64)
    good = chain_terms.point_jacobians(pt.points, idx, nodes, parent, w_pos, w_rot, dg, dh,
                                       level, local)  # fmt: skip
    assert good.shape == (3, 3, 3 * len(nodes))
    with pytest.raises(ValueError, match=r"^idx[: ]"):
        chain_terms.point_jacobians(pt.points, idx + 1, nodes, parent, w_pos, w_rot, dg, dh,
                                    level, local)  # fmt: skip
    with pytest.raises(ValueError, match=r"^w_rot[: ]"):
        chain_terms.point_jacobians(pt.points, idx, nodes, parent, w_pos, w_rot[:-1], dg, dh,
                                    level, local)  # fmt: skip
    with pytest.raises(ValueError, match=r"^points[: ]"):
        chain_terms.point_jacobians(pt.points[:-1], idx[:1], nodes, parent, w_pos, w_rot, dg,
                                    dh, level, local)  # fmt: skip


def test_weighted_hessian_and_terms_check_the_term_arrays(point):
    model, pt = point
    n = len(pt.nodes)
    mu = np.array([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"^count[: ]"):
        chain_terms.tip_normal_terms(1, n, pt.tip, pt.tip_jacobian, mu, pt.normal,
                                     pt.normal_jacobian, mu)  # fmt: skip
    jacs, pts, is_dir, levels, mus, t = chain_terms.tip_normal_terms(
        2, n, pt.tip, pt.tip_jacobian, mu, pt.normal, pt.normal_jacobian, mu
    )
    assert t == 2 and list(is_dir) == [False, True]
    d2top, domega = model.local_second(pt)
    args = [pt.omega, pt.nodes, pt.parent, d2top, domega, jacs, pts, is_dir, levels, mus]
    assert chain_terms.weighted_hessian(*args).shape == (3 * n, 3 * n)
    for k, name in ((6, "pts"), (8, "levels"), (9, "mus")):
        bad = list(args)
        bad[k] = args[k][:1]
        with pytest.raises(ValueError, match=rf"^{name}:"):
            chain_terms.weighted_hessian(*bad)
    bad = list(args)
    bad[3] = d2top[:-1]
    with pytest.raises(ValueError, match=r"^d2top[: ]"):
        chain_terms.weighted_hessian(*bad)


def test_clearance_kernels_check_pairs_and_obstacles(point):
    model, pt = point
    members, member_module, kinds, params, ob_centre, ob_radius = model.kernel_model[1:7]
    screen = (pt.points, members, member_module, pt.nodes, kinds, params, ob_centre, ob_radius)
    pairs = clearance.screen_pairs(*screen, np.inf)[0]
    assert len(pairs) == len(kinds) * len(members)  # every pair, within an infinite reach
    with pytest.raises(ValueError, match=r"^ob_radius[: ]"):
        clearance.screen_pairs(*screen[:7], ob_radius[:0], np.inf)
    bad_members = members.copy()
    bad_members[0, 1] = len(pt.points)
    with pytest.raises(ValueError, match=r"^member_index[: ]"):
        clearance.screen_pairs(pt.points, bad_members, *screen[2:], np.inf)
    if pt.d2g is None:
        model.local_second(pt)
    ia = np.ascontiguousarray(members[pairs[:2, 1], 0])
    ib = np.ascontiguousarray(members[pairs[:2, 1], 1])
    obs = np.ascontiguousarray(pairs[:2, 0])
    ga = np.ones((2, 3))
    rest = (pt.nodes, pt.parent, pt.w_pos, pt.w_rot, pt.dg, pt.dh, pt.d2g, pt.d2h, model.level,
            model.local)  # fmt: skip
    world, jab = clearance.clearance_world(pt.points, ia, ib, obs, ga, ga, np.ones(2), kinds,
                                           params, 0.1, *rest)  # fmt: skip
    assert world.shape == (3 * len(pt.nodes),) * 2 and jab.shape[0] == 4
    with pytest.raises(ValueError, match=r"^obs[: ]"):
        clearance.clearance_world(pt.points, ia, ib, obs + len(kinds), ga, ga, np.ones(2), kinds,
                                  params, 0.1, *rest)  # fmt: skip
    with pytest.raises(ValueError, match=r"^w[: ]"):
        clearance.clearance_world(pt.points, ia, ib, obs, ga, ga, np.ones(3), kinds, params, 0.1,
                                  *rest)  # fmt: skip
