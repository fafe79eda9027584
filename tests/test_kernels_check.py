"""The compiled check kernel (vgt.kernels.check) against the numpy oracles of tests/support.

The whole check is compared field by field with the numpy check in
test_compiled_check.py; here the kernel itself: its kinematics and joints
against tests/support/chain_oracle.py, its clearances against
tests/support/distance_oracle.py, its report of a module that cannot be
assembled, and its argument checks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import vgt
from vgt.distance import PARAM_SIZE, pack_obstacles
from vgt.kernels import check as kc
from vgt.obstacles import Box, Capsule, Sphere
from vgt.truss import member_table

from tests.support import chain_oracle
from tests.support import distance_oracle as dist_oracle


def _outputs(n, k, m):
    return (
        np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((9 * n + 3, 3)),
        np.empty((n, 3, 3)), np.empty(n, dtype=np.uint8), np.empty((k, m)), np.empty(m),
        np.empty(k),
    )  # fmt: skip


OBSTACLES = (
    Sphere([900.0, 300.0, 0.0], 150.0),
    Capsule([600.0, -400.0, -200.0], [1500.0, -300.0, 300.0], 80.0),
    Box([1800.0, 200.0, 400.0], [120.0, 200.0, 90.0], np.eye(3)[[1, 0, 2]] * [[-1], [1], [1]]),
)


def test_check_kernel_imports_only_libc_and_the_other_kernels():
    """Its cimports pull in ``vgt.kernels.kinematics`` (hence the package): read its source."""
    source = (Path(__file__).parents[1] / "src" / "vgt" / "kernels" / "check.pyx").read_text()
    imports = [
        line.split()[1]
        for line in source.splitlines()
        if line.startswith(("from ", "import ", "cimport "))
    ]
    assert imports and all(
        name.startswith("libc.") or name in (".distance", ".kinematics") for name in imports
    ), imports


@pytest.mark.parametrize("n", [1, 3, 20])
def test_check_kernel_matches_the_oracles(n):
    geom = vgt.paper_example().module
    rng = np.random.default_rng(40 + n)
    act = rng.uniform(geom.actuator_min, geom.actuator_max, (n, 3))
    ends = member_table(n, True).ends
    kinds, params = pack_obstacles(OBSTACLES)
    out = _outputs(n, len(OBSTACLES), len(ends))
    _, nodes, rots, points, parent, status, clear, per_member, per_obstacle = out
    first, residual, smallest, worst = kc.check_state(
        geom.packed, act, ends, kinds, params, 5.0, *out
    )
    assert first == -1 and 0.0 <= residual <= 1e-11 and not status.any()
    o_nodes, o_rots, o_theta, _, ok = chain_oracle.chain_fk(geom, act)
    assert ok.all()
    scale = float(np.abs(o_nodes).max())
    np.testing.assert_allclose(nodes, o_nodes, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(rots, o_rots, rtol=0, atol=1e-10)
    o_points, o_parent = chain_oracle.world_joints(geom, o_nodes, o_rots, o_theta)
    np.testing.assert_allclose(points, o_points, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(parent, o_parent, rtol=0, atol=1e-10)
    seg = o_points[ends]
    d, _, _ = dist_oracle.distances(OBSTACLES, seg[:, 0], seg[:, 1])
    np.testing.assert_allclose(clear, d - 5.0, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(per_member, clear.min(axis=0), rtol=0, atol=0)
    np.testing.assert_allclose(per_obstacle, clear.min(axis=1), rtol=0, atol=0)
    assert smallest == clear.min() and worst == np.argmin(clear)


def test_check_kernel_reports_the_first_module_it_cannot_assemble():
    geom = vgt.paper_example().module
    act = np.full((4, 3), 0.5 * (geom.actuator_min + geom.actuator_max))
    act[2] = [100.0, 100.0, 1000.0]  # breaks the triangle inequality
    ends = member_table(4, True).ends
    out = _outputs(4, 0, len(ends))
    kinds, params = np.zeros(0, np.int64), np.zeros((0, PARAM_SIZE))
    first, residual, smallest, worst = kc.check_state(
        geom.packed, act, ends, kinds, params, 0.0, *out
    )
    assert first == 2 and np.isnan(residual) and np.isnan(smallest) and worst == -1
    assert out[5][2] != 0 and np.isnan(out[1]).all()  # its status; NaN nodes


def test_check_kernel_rejects_mismatched_arguments():
    geom = vgt.paper_example().module
    act = np.full((2, 3), 0.5 * (geom.actuator_min + geom.actuator_max))
    ends = member_table(2, True).ends
    kinds, params = pack_obstacles(OBSTACLES)
    with pytest.raises(ValueError, match="points"):
        out = list(_outputs(2, 3, len(ends)))
        out[3] = np.empty((20, 3))
        kc.check_state(geom.packed, act, ends, kinds, params, 0.0, *out)
    with pytest.raises(ValueError, match="ends"):
        bad = ends.copy()
        bad[0, 1] = 9 * 2 + 3
        kc.check_state(geom.packed, act, bad, kinds, params, 0.0, *_outputs(2, 3, len(ends)))
    with pytest.raises(ValueError, match="params"):
        kc.check_state(
            geom.packed, act, ends, kinds, params[:2].copy(), 0.0, *_outputs(2, 3, len(ends))
        )
