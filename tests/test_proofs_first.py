"""A target proved unreachable is answered before the search is imported.

Each case runs in a new Python process, so nothing an earlier test imported
hides an import: the three proofs of the default planner (beyond the maximum
reach, inside a solid, enclosed by obstacles) import neither the structured
search nor its SQP (the compiled kernels, ``vgt.kernels``, load with ``vgt``
in about a millisecond: nothing compiles on first use); as a control, a plan
that needs the search (its solves counted) imports both.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

_PLAN = """
import json, sys
import numpy as np
import vgt
from vgt.scene import PaperModel, PlannerOptions, Scene
from tests.support.physical_oracle import cage_walls, random_rotation

paper = vgt.paper_example()
case = sys.argv[1]
if case == "beyond_reach":
    scene, target = paper, np.array([9000.0, 0.0, 0.0])
elif case == "inside_a_solid":  # the paper's sphere: its centre is 300 deep, the plate's radius 274
    scene, target = paper, np.array([400.0, 400.0, 400.0])
elif case == "enclosed":
    base = paper.module
    act = np.full((4, 3), 0.5 * (base.actuator_min + base.actuator_max))
    target = vgt.chain.chain_fk(base, act).tip
    walls = cage_walls(target, 450.0, 30.0, random_rotation(np.random.default_rng(1)))
    planner = PlannerOptions(clearance=5.0, member_radius=5.0)
    scene = Scene(base, 4, paper=PaperModel(weights=np.float64(0.01)), planner=planner,
                  obstacles=tuple(walls))
else:  # a free target: the search runs
    scene, target = paper, np.array([2350.0, -126.0, -126.0])
res = vgt.plan(scene, target)
SEARCH = ("vgt.planning.physical.structured_search", "vgt.planning.physical.structured_sqp")
print(json.dumps({
    "status": res.status,
    "message": res.message,
    "n_solves": res.diagnostics["n_solves"],
    "search": sorted(m for m in SEARCH if m in sys.modules),
}))
"""


def _run(case: str) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", _PLAN, case],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    return json.loads(out.stdout)


@pytest.mark.parametrize(
    ("case", "words"),
    [
        ("beyond_reach", "exceeds the maximum reach"),
        ("inside_a_solid", "inside obstacle 0 (sphere)"),
        ("enclosed", "it is enclosed by obstacles"),
    ],
)
def test_a_proof_answers_before_the_search_loads(case, words):
    got = _run(case)
    assert got["status"] == "unreachable" and got["n_solves"] == 0
    assert words in got["message"] and "proved" in got["message"]
    assert got["search"] == []


def test_a_plan_that_searches_loads_its_kernels():
    got = _run("free")
    assert got["status"] == "converged" and got["n_solves"] > 0
    assert len(got["search"]) == 2, got


def test_cli_proof_reports_a_proved_answer_without_the_search():
    # `vgt plan --target 9000 0 0 --json`: the proof's answer on stdout, exit 1 (goal not met)
    code = (
        "import sys; from vgt.cli import main; rc = main(sys.argv[1:]);"
        "print('vgt.planning.physical.structured_search' in sys.modules, file=sys.stderr);"
        "sys.exit(rc)"
    )
    args = ["plan", "--target", "9000", "0", "0", "--json"]
    out = subprocess.run(
        [sys.executable, "-c", code, *args], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 1
    data = json.loads(out.stdout)
    assert data["status"] == "unreachable" and data["success"] is False
    assert data["solve_time_s"] >= 0.0
    assert out.stderr.strip().splitlines()[-1] == "False"
