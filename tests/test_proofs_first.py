"""A target proved unreachable is answered before the search is imported.

Each case runs in a new Python process, so nothing an earlier test imported
hides an import: the proofs of the default planner (beyond the maximum
reach, beyond the stroke-limited reach, inside a solid, enclosed by obstacles)
import neither the structured search nor its SQP; as a control, a plan that
needs the search (its solves counted) imports both. The stroke-limited reach is
built once per design and read from its disk cache in a later process (never
built again there). ``import vgt`` loads no compiled kernel (``vgt.kernels``,
each loaded on first use) and no solver, and a proof answers before any kernel
loads but the obstacles' distances (and within 5 ms, the best of five new
processes on this shared machine, for the reach and end-plate proofs).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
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
if sys.argv[2:] == ["cached"]:  # the bounds must come from the disk cache: no branch and bound
    from vgt.planning.physical import stroke_reach

    def _no_build(*args, **kwargs):
        raise AssertionError("the stroke-limited reach was built again")

    stroke_reach._maximise = _no_build
if case == "beyond_reach":
    scene, target = paper, np.array([9000.0, 0.0, 0.0])
elif case == "beyond_the_stroke":  # within n (2 l + s) = 3096, beyond the stroke's 2550
    scene, target = paper, np.array([2700.0, 0.0, 0.0])
elif case == "sideways":  # within 2550, beyond the stroke's reach in that direction
    scene, target = paper, np.array([0.0, 2000.0, 0.0])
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
    "solve_time_s": res.solve_time,
    "search": sorted(m for m in SEARCH if m in sys.modules),
}))
"""


def _run(case: str, *extra: str, cache_dir=None) -> dict:
    env = dict(os.environ)
    if cache_dir is not None:
        env["VGT_CACHE_DIR"] = str(cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", _PLAN, case, *extra],
        cwd=ROOT,
        env=env,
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


@pytest.mark.parametrize(
    ("case", "words"),
    [
        ("beyond_the_stroke", "exceeds the stroke-limited reach 2550"),
        ("sideways", "in its direction"),
    ],
)
def test_the_stroke_proof_is_built_once_then_read_from_disk(case, words, tmp_path):
    first = _run(case, cache_dir=tmp_path)  # builds the bounds, stores them
    assert first["status"] == "unreachable" and first["n_solves"] == 0
    assert words in first["message"] and "proved by interval branch and bound" in first["message"]
    assert list(tmp_path.glob("stroke_reach-*.json"))
    again = _run(case, "cached", cache_dir=tmp_path)  # a new process: read, not built
    assert again["message"] == first["message"] and again["n_solves"] == 0
    assert again["search"] == []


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


# A new process that records which compiled kernels and solvers are loaded when the proof
# answers (a spy on the planner's proof step) and the plan's solve_time. The scene is read
# from examples/paper.toml, whose stroke is written out: vgt.paper_example() derives the
# stroke from the rods by the chain's inverse kinematics, which loads that kernel.
_AT_PROOF = """
import json, sys
import numpy as np
import vgt
from vgt.planning.physical import structured
from vgt.scene import PaperModel, PlannerOptions, Scene

WATCH = ("scipy.optimize", "scipy.linalg", "scipy.ndimage")
seen = {}
proof = structured._named_proof

def spy(scene, target):
    got = proof(scene, target)
    seen["loaded"] = sorted(m for m in sys.modules if m.startswith("vgt.kernels.")
                            or m in WATCH and m not in seen["before"])
    return got

structured._named_proof = spy
paper = vgt.load_scene("examples/paper.toml")
case, target = sys.argv[1], np.array(json.loads(sys.argv[2]))
scene = paper
if case == "enclosed":
    from tests.support.physical_oracle import cage_walls, random_rotation  # loads scipy

    walls = cage_walls(target, 450.0, 30.0, random_rotation(np.random.default_rng(1)))
    planner = PlannerOptions(clearance=5.0, member_radius=5.0)
    scene = Scene(paper.module, 4, paper=PaperModel(weights=np.float64(0.01)), planner=planner,
                  obstacles=tuple(walls))
assert not any(m.startswith("vgt.kernels.") for m in sys.modules)
seen["before"] = sorted(m for m in WATCH if m in sys.modules)
res = vgt.plan(scene, target)
print(json.dumps({"status": res.status, "proof": res.diagnostics.get("proof"),
                  "solve_time_s": res.solve_time, "at_proof": seen["loaded"]}))
"""


def _python(code: str, *args: str) -> str:
    """The stdout of ``python -c code args`` in a new process, at the repository's root."""
    out = subprocess.run(
        [sys.executable, "-c", code, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    return out.stdout


def _enclosed_target() -> list[float]:
    import vgt

    base = vgt.paper_example().module
    act = np.full((4, 3), 0.5 * (base.actuator_min + base.actuator_max))
    return vgt.chain.chain_fk(base, act).tip.tolist()


@pytest.mark.parametrize(
    ("case", "proof", "loaded"),
    [
        ("beyond_reach", "max_reach", []),
        # the end plate's and the enclosure's proofs measure the obstacles' signed distances,
        # whose closed forms are written once, in the compiled core
        ("inside_a_solid", "end_plate", ["vgt.kernels.distance"]),
        # the flood fill on numpy alone (no scipy.ndimage, whose import alone took 35-70 ms
        # here); the stroke hole's proof before it, for a target this close to the base, reads
        # the straight chain's reach from its disk cache (measured, the symmetric face angle
        # loads the kinematics kernel)
        ("enclosed", "enclosure", ["vgt.kernels.distance"]),
    ],
)
def test_a_proof_answers_before_the_kernels_load(case, proof, loaded):
    """What is loaded when the proof answers, in a new process. Its time (issue 22's 5 ms)
    is measured by benchmarks/bench_proofs.py, not asserted here: beside another test
    worker a new process's first calls take 2-3 times as long."""
    target = {"beyond_reach": [9000.0, 0.0, 0.0], "inside_a_solid": [400.0, 400.0, 400.0]}
    where = target.get(case) or _enclosed_target()
    # a design's first use computes its stroke bounds once (on the kernels) into the disk
    # cache: on a fresh machine that is this process; the second reads them
    _python(_AT_PROOF, case, json.dumps(where))
    got = json.loads(_python(_AT_PROOF, case, json.dumps(where)))
    assert got["status"] == "unreachable" and got["proof"] == proof
    assert got["at_proof"] == loaded  # no solver, no other kernel, before the proof answered
    assert got["solve_time_s"] > 0


def test_import_vgt_loads_no_kernel_and_no_solver():
    code = (
        "import sys, json, vgt; from vgt import plan, Scene, fk, ik, servo, statics, track;"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith(('vgt.kernels.',"
        " 'scipy.optimize', 'scipy.linalg', 'vgt.planning.physical', 'vgt.motion', 'vgt.maps',"
        " 'vgt.viz', 'dask')))))"
    )
    assert json.loads(_python(code)) == []


def test_a_kernel_loads_on_first_use_and_each_name_stays_importable():
    code = (
        "import sys, vgt, vgt.kernels as k; assert 'vgt.kernels.paper' not in sys.modules;"
        "from vgt.kernels import paper; assert k.paper is paper and k.MODULES[1] == 'paper';"
        "assert all(getattr(k, m).__name__ == 'vgt.kernels.' + m for m in k.MODULES);"
        "from vgt.distance import PARAM_SIZE, SPHERE; from vgt.module.equations import REL_TOL;"
        "assert PARAM_SIZE == k.distance.PARAM_SIZE and SPHERE == k.distance.SPHERE;"
        "assert REL_TOL == k.kinematics.REL_TOL; print('ok')"
    )
    assert _python(code).strip() == "ok"
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        import vgt.kernels

        _ = vgt.kernels.nope
