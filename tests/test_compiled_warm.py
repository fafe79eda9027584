"""``vgt.compiled.warm.warm_up`` leaves the planners' hot kernels compiled in the process."""

from __future__ import annotations

from vgt.compiled import chain_terms, clearance, kinematics, sqp_terms
from vgt.compiled.warm import warm_up


def test_warm_up_compiles_the_kernels_of_a_plan():
    assert warm_up() >= 0.0
    kernels = {
        "screen_pairs": clearance.screen_pairs,
        "pair_rows": chain_terms.pair_rows,
        "tip_normal_jacobians": chain_terms.tip_normal_jacobians,
        "lagrangian_curvature": sqp_terms.lagrangian_curvature,
        "linearisation": sqp_terms.linearisation,
        "chain_state": kinematics._chain_state_core,
        "chain_derivatives": kinematics._chain_derivatives_core,
        "chain_second": kinematics._chain_second_core,
    }
    missing = [name for name, k in kernels.items() if not k.signatures]
    assert not missing, missing
