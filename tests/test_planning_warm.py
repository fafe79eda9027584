"""``vgt.planning.warm.warm_up`` leaves the planners' hot kernels compiled in the process."""

from __future__ import annotations

from vgt.compiled import chain_point, polish, sqp_terms
from vgt.planning.warm import warm_up


def test_warm_up_compiles_the_kernels_of_a_plan():
    assert warm_up() >= 0.0
    # every numba kernel an SQP iteration on the compiled model calls from Python (the Cython
    # ones, vgt.kernels.chain_point, vgt.kernels.dual_qp and vgt.kernels.sqp_terms, are compiled
    # at install)
    kernels = {
        "point_values": chain_point.point_values,
        "line_search": sqp_terms.line_search,
        "trial_point": sqp_terms.trial_point,
        "polish_tip": polish.polish_tip,  # after an exact solve
    }
    missing = [name for name, k in kernels.items() if not k.signatures]
    assert not missing, missing
