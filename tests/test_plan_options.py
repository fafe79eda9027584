"""One way to plan: ``vgt.plan`` with one typed options object per method.

- every field is validated on construction (InputError naming it and the value);
- an option of the other solver is an error, never a switch of algorithm;
- keyword options are the same plan as the options object;
- the old entry points warn and give ``vgt.plan``'s answer.
"""

import numpy as np
import pytest

import vgt
from vgt import DefaultOptions, InputError, PaperOptions
from vgt.planning.api import paper_problem

from tests.support.paper_oracle import slsqp_best

TARGET = (2350.0, -126.0, -126.0)  # the paper's scene: a plan of both methods succeeds


@pytest.fixture(scope="module")
def scene():
    return vgt.paper_example()


@pytest.mark.parametrize(
    ("cls", "field", "value"),
    [
        (DefaultOptions, "solver", "newton"),
        (DefaultOptions, "max_iter", 0),
        (DefaultOptions, "max_iter", 2.5),
        (DefaultOptions, "n_starts", True),
        (DefaultOptions, "seed", -1),
        (DefaultOptions, "margin", float("nan")),
        (DefaultOptions, "reach_tol", 0.0),
        (DefaultOptions, "start", [[500.0, 500.0]]),
        (DefaultOptions, "start", [[500.0, 500.0, float("inf")]]),
        (DefaultOptions, "time_limit", -1.0),
        (DefaultOptions, "warm_start", 1),
        (DefaultOptions, "kkt_tol", -1e-9),
        (DefaultOptions, "screen_slack", "wide"),
        (DefaultOptions, "reference", "yes"),
        (PaperOptions, "solver", "ipopt"),
        (PaperOptions, "x0", [0.0, float("nan")]),
        (PaperOptions, "max_iter", 0),
        (PaperOptions, "lambda0", -1.0),
        (PaperOptions, "eta", 0.7),
        (PaperOptions, "eps2", -1.0),
        (PaperOptions, "hessian_safeguard", "flip"),
        (PaperOptions, "qp_solver", "no-such-solver"),
        (PaperOptions, "record_history", "no"),
    ],
)
def test_a_bad_field_is_an_input_error_naming_it(cls, field, value):
    with pytest.raises(InputError, match=field) as err:
        cls(**{field: value})
    assert err.value.name == field


@pytest.mark.parametrize(
    ("cls", "solver", "field", "value", "owner"),
    [
        (DefaultOptions, "structured", "ftol", 1e-9, "slsqp"),
        (DefaultOptions, "structured", "homotopy_steps", 2, "slsqp"),
        (DefaultOptions, "structured", "screen", 1.0, "slsqp"),
        (DefaultOptions, "slsqp", "reference", False, "structured"),
        (DefaultOptions, "slsqp", "screen_slack", 0.1, "structured"),
        (PaperOptions, "fast", "lambda0", 1.0, "sqp"),
        (PaperOptions, "fast", "eps1", 1e-6, "sqp"),
        (PaperOptions, "sqp", "kkt_tol", 1e-8, "fast"),
        (PaperOptions, "sqp", "sides", 2, "fast"),
    ],
)
def test_an_option_of_the_other_solver_is_an_error(cls, solver, field, value, owner):
    with pytest.raises(InputError, match=f'solver "{owner}" only') as err:
        cls(solver=solver, **{field: value})
    assert err.value.name == field
    cls(solver=owner, **{field: value})  # the solver it belongs to takes it


def test_keyword_options_are_the_options_object(scene):
    kw = vgt.plan(scene, TARGET, method="paper", solver="fast", kkt_tol=1e-10)
    opts = PaperOptions(solver="fast", kkt_tol=1e-10)
    obj = vgt.plan(scene, TARGET, method="paper", options=opts)
    assert kw.success and obj.success
    np.testing.assert_array_equal(kw.nodes, obj.nodes)
    # and both are problem (17)'s optimum, as scipy's SLSQP finds it
    p = paper_problem(scene, TARGET)
    assert kw.objective <= slsqp_best(p, [p.x0]) * (1 + 1e-6)
    # keywords override the object's fields
    over = vgt.plan(scene, TARGET, method="paper", options=PaperOptions(), solver="fast")
    assert over.method == "paper_fast"


def test_options_of_the_other_method_and_unknown_keywords_are_refused(scene):
    with pytest.raises(InputError, match="PaperOptions") as err:
        vgt.plan(scene, TARGET, options=PaperOptions())
    assert err.value.name == "options"
    with pytest.raises(InputError, match="eps1"):
        vgt.plan(scene, TARGET, eps1=1e-6)  # a paper option given to the default method
    with pytest.raises(InputError, match="ftol"):
        vgt.plan(scene, TARGET, method="paper", ftol=1e-9)


def test_a_valid_cached_option_does_not_let_an_invalid_equal_one_through(scene):
    vgt.plan(scene, TARGET, method="paper", record_history=True)
    with pytest.raises(InputError, match="record_history"):
        vgt.plan(scene, TARGET, method="paper", record_history=1)  # 1 == True, not a flag


def test_auto_is_the_structured_solver():
    assert DefaultOptions(solver="auto") == DefaultOptions() == DefaultOptions(solver="structured")


def test_the_paper_method_tightens_eps2_so_converged_is_feasible(scene):
    # the paper's eps2 = 1e-5 bounds the sum of violations; vgt.plan's default (1e-7) makes
    # a converged plan meet the success test (largest violation <= 1e-6)
    res = vgt.plan(scene, TARGET, method="paper")
    assert res.status == "converged" and res.success
    assert res.max_violation <= vgt.planning.FEASIBILITY_TOL


@pytest.mark.parametrize(
    ("name", "kwargs", "same"),
    [
        ("plan", {"method": "paper"}, {"method": "paper"}),
        ("plan_structured", {}, {}),
    ],
)
def test_old_entry_points_warn_and_give_vgt_plans_answer(scene, name, kwargs, same):
    with pytest.warns(DeprecationWarning, match=name):
        old = getattr(vgt.planning, name)(scene, TARGET, **kwargs)
    new = vgt.plan(scene, TARGET, **same)
    assert old.status == new.status and old.success
    np.testing.assert_allclose(old.nodes, new.nodes, atol=1e-9)


def test_physical_planner_warns_and_plans_with_slsqp(scene):
    with pytest.warns(DeprecationWarning, match="PhysicalPlanner"):
        planner = vgt.planning.PhysicalPlanner(scene, TARGET, warm_start=False)
    res = planner.plan()
    assert res.success and res.diagnostics["planner"] == "slsqp"
    ref = vgt.plan(scene, TARGET, solver="slsqp", warm_start=False)
    np.testing.assert_allclose(res.actuators, ref.actuators, atol=1e-9)


@pytest.mark.parametrize("solver", ["sqp", "fast"])
def test_paper_options_defaults_are_the_solvers_own(solver):
    # PaperOptions lists each solver's fields with their defaults: they must be the solver's
    # (eps2 excepted, tightened on purpose), or a plan would silently run with other settings
    import inspect

    from vgt.planning import PaperOptions, solve_paper_fast, solve_paper_sqp

    fn = {"sqp": solve_paper_sqp, "fast": solve_paper_fast}[solver]
    params = inspect.signature(fn).parameters
    for name, default in PaperOptions.ONLY[solver].items():
        if name == "eps2" or name not in params:
            continue
        assert params[name].default == default, name
