"""Until numba goes: the Cython SQP kernels against the numba ones they replace, on real plans.

Temporary (the lead deletes it with ``vgt.compiled``). The arguments are
captured from the planner's own calls while it plans seeded random scenes
(``tests.support.physical_oracle.random_case``) of 3, 6 and 20 modules with
spheres, capsules and boxes; each Cython kernel (``vgt.kernels.dual_qp``,
...) is then called on them beside its numba twin (``vgt.compiled.*``), and
the results must agree bit for bit (the port keeps the order of the
floating-point operations).
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.compiled import dual_qp as nb_dual_qp
from vgt.compiled import sqp_terms as nb_sqp_terms
from vgt.kernels import dual_qp
from vgt.planning.physical import structured_sqp

from tests.support.physical_oracle import random_case

SIZES = (3, 6, 20)
KINDS = ("sphere", "capsule", "box")


def _copy(v):
    return np.array(v, copy=True) if isinstance(v, np.ndarray) else v


@pytest.fixture(scope="module")
def captured():
    """``{kernel name: [argument tuples]}`` of the planner's calls on the random scenes."""
    module = structured_sqp.sqp_terms  # whichever module the planner calls (numba or Cython)
    names = ("dense_step",)
    seen: dict[str, list] = {name: [] for name in names}
    originals = {name: getattr(module, name) for name in names}

    def recorder(name):
        def record(*args):
            seen[name].append(tuple(_copy(v) for v in args))
            return originals[name](*args)

        return record

    try:
        for name in names:
            setattr(module, name, recorder(name))
        for n in SIZES:
            for i, kind in enumerate(KINDS):
                case = random_case(np.random.default_rng([n, i, 11]), n, kinds=(kind,))
                vgt.plan(case.scene, case.target)
    finally:
        for name, fn in originals.items():
            setattr(module, name, fn)
    return seen


def _same(a, b, where: str) -> None:
    """``a`` and ``b`` equal to the bit (NaN where NaN), tuples item by item."""
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for k, (u, v) in enumerate(zip(a, b, strict=True)):
            _same(u, v, f"{where}[{k}]")
        return
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=where)


def test_dual_qp_matches_numba_on_the_qps_of_plans(captured):
    calls = captured["dense_step"]
    assert len(calls) >= 30
    for k, (h, g, j_eq, c_eq, j_in, c_in, y, radius, penalty, _) in enumerate(calls):
        c_qp = nb_sqp_terms.qp_row_values(j_in, c_in)
        qp = nb_sqp_terms.dense_qp(h, g, j_eq, c_eq, j_in, c_qp, y, radius, penalty)
        want = nb_dual_qp.solve_qp(*qp, len(c_eq))
        got = dual_qp.solve_qp(*qp, len(c_eq))
        _same(got, want, f"solve_qp, call {k}")
