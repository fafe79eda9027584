"""The CLI package: shared parts, --version, python -m vgt, --solver, statuses, no cycle."""

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vgt
from vgt.cli import main
from vgt.cli.common import EXIT_BAD_INPUT, EXIT_GOAL_NOT_MET, EXIT_OK
from vgt.motion import MOTION_STATUS_MESSAGES
from vgt.planning import STATUS_MESSAGES
from vgt.planning.paper import data as pd

SRC = Path(__file__).parent.parent / "src"
CLI = SRC / "vgt" / "cli"


def test_exit_codes_are_the_documented_ones():
    assert (EXIT_OK, EXIT_GOAL_NOT_MET, EXIT_BAD_INPUT) == (0, 1, 2)


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"vgt {vgt.__version__}"


def test_python_dash_m_vgt():
    # the package the tests import (installed or editable: its extensions are built there)
    env = {**os.environ, "PYTHONPATH": str(Path(vgt.__file__).parents[1])}
    run = subprocess.run(
        [sys.executable, "-m", "vgt", "--version"], capture_output=True, text=True, env=env
    )
    assert run.returncode == 0 and run.stdout.strip() == f"vgt {vgt.__version__}"
    run = subprocess.run(
        [sys.executable, "-m", "vgt", "fk", "--lengths", "500", "560", "620", "--json"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert run.returncode == 0
    np.testing.assert_allclose(
        json.loads(run.stdout)["tip"], [804.9190, -5.2549, 102.5016], atol=1e-4
    )
    run = subprocess.run(
        [sys.executable, "-m", "vgt", "fk", "--lengths", "inf", "1", "1"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "finite" in run.stderr
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize("solver", ["sqp", "fast"])
def test_plan_solver_option_reaches_the_paper_outputs(capsys, solver):
    target = [str(v) for v in pd.PAPER_TARGETS[1]]
    argv = ["plan", "--target", *target, "--method", "paper", "--solver", solver, "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == f"paper_{solver}"
    np.testing.assert_allclose(out["tip"], pd.PAPER_OUTPUTS[1], atol=0.01)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["plan", "--target", "1", "2", "3", "--method", "paper", "--solver", "x"], "--solver"),
        (["plan", "--target", "1", "2", "3", "--solver", "fast"], "--method paper only"),
        (["plan", "--target", "1", "nan", "3"], "finite"),
        (["move", "--target", "1", "2", "3", "--rate", "nan"], "finite"),
        (["move", "--target", "1", "2", "3", "--rate", "-1"], "--rate"),
        (["move", "--target", "1", "2", "inf"], "finite"),
        (["ik", "--nodes", "1", "inf", "3"], "finite"),
        (["bogus"], "invalid choice"),
        ([], "required"),
    ],
)
def test_bad_input_is_one_line_exit_2(capsys, argv, needle):
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_batch_with_a_solver_plans_each_target_with_it(tmp_path, capsys):
    path = tmp_path / "t.csv"
    np.savetxt(path, pd.PAPER_TARGETS[1:3], delimiter=",")
    argv = ["plan", "--targets", str(path), "--method", "paper", "--solver", "fast"]
    assert main([*argv, "--workers", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["tip"], pd.PAPER_OUTPUTS[1:3], atol=0.01)


def _move_json(capsys, target) -> tuple[int, dict]:
    code = main(["move", "--target", *target, "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_move_status_from_a_colliding_start_is_a_documented_motion_status(capsys):
    code, out = _move_json(capsys, ["2433", "-85", "100"])
    assert code == EXIT_GOAL_NOT_MET and out["success"] is False
    assert out["status"] == out["motion_status"] == "start_not_clear"
    assert out["status"] in MOTION_STATUS_MESSAGES


def test_move_to_an_unplannable_target_reports_the_planner_status(capsys):
    code, out = _move_json(capsys, ["9000", "0", "0"])
    assert code == EXIT_GOAL_NOT_MET and out["success"] is False
    assert out["motion_status"] == "goal_not_planned"
    assert out["status"] in {**STATUS_MESSAGES, **MOTION_STATUS_MESSAGES}


def _imports(path: Path) -> set[str]:
    """Modules of the vgt.cli package that ``path`` imports (relative names resolved)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                names.add(node.module.split(".")[0])
            else:
                names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("vgt.cli"):
            names.add(node.module.removeprefix("vgt.cli").lstrip(".") or "__init__")
    return names


def test_no_import_cycle_in_the_cli_package():
    # commands import only common; common imports no command; nothing imports the package
    for path in CLI.glob("*.py"):
        deps = _imports(path)
        if path.stem == "__init__":
            continue
        if path.stem == "common":
            assert deps == set(), deps
        else:
            assert deps <= {"common"}, (path.stem, deps)
    modules = {p.stem for p in CLI.glob("*.py")} - {"__init__", "common"}
    assert {"fk", "ik", "plan", "reproduce", "move"} <= modules
    # and the old flat files are gone
    assert not list((SRC / "vgt").glob("cli*.py"))


@pytest.mark.parametrize(
    "argv",
    [
        ["--target", "2433", "-85", "100", "--method", "paper"],
        ["--target", "2300", "-150", "-150", "--method", "paper"],
        ["--target", "2300", "-150", "-150", "--method", "paper", "--solver", "fast"],
        ["--target", "9000", "0", "0"],
        ["--target", "2433", "-85", "100"],
    ],
)
def test_plan_statuses_are_documented_and_match_the_exit_code(capsys, argv):
    code = main(["plan", *argv, "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["status"] in STATUS_MESSAGES
    assert code == (EXIT_OK if out["success"] else EXIT_GOAL_NOT_MET)
    assert out["success"] == (out["status"] == "converged")
