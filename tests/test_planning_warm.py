"""``vgt.planning.warm.warm_up`` leaves the planners' hot kernels compiled in the process."""

from __future__ import annotations

from vgt.compiled import lifted
from vgt.planning.warm import warm_up


def test_warm_up_compiles_the_kernels_of_a_plan():
    assert warm_up() >= 0.0
    # every numba kernel a plan calls from Python: the long chains' lifted terms (the rest of an
    # SQP iteration, vgt.kernels.chain_point, polish, dual_qp and sqp_terms, is Cython, compiled
    # at install)
    kernels = {"lifted_iteration_terms": lifted.lifted_iteration_terms}
    missing = [name for name, k in kernels.items() if not k.signatures]
    assert not missing, missing
