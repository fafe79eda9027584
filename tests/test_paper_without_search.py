"""The paper method plans without the physical planner's search: it never imports it.

Each case runs in a new Python process, so nothing an earlier test imported
hides an import. As a control, a default-method plan that searches does import
it (else the check would prove nothing).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

_RUN = """
import json, sys
import vgt
from vgt.cli import main

case, out = sys.argv[1], sys.argv[2]
paper = vgt.paper_example()
if case == "reproduce":
    status = str(main(["reproduce", "--out", out]))
elif case == "cli_fast":
    status = str(main(["plan", "--target", "2433", "-85", "100", "--method", "paper",
                       "--solver", "fast", "--json"]))
elif case == "default":
    status = vgt.plan(paper, (2350.0, -126.0, -126.0)).status
else:
    kw = {"solver": "fast"} if case == "fast" else {}
    res = vgt.plan(paper, (2433.0, -85.0, 100.0), method="paper", **kw)
    status = f"{res.status} {res.verdict}"
search = "vgt.planning.physical.structured_search" in sys.modules
print(json.dumps({"status": status, "search": search}), file=sys.stderr)
"""


def _run(case: str, tmp_path: Path) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", _RUN, case, str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    return json.loads(proc.stderr.strip().splitlines()[-1])


@pytest.mark.parametrize(
    ("case", "status"),
    [
        ("fast", "converged ok"),
        ("algorithm1", "converged ok"),
        ("cli_fast", "0"),
        ("reproduce", "0"),
    ],
)
def test_the_paper_method_does_not_import_the_search(case, status, tmp_path):
    got = _run(case, tmp_path)
    assert got == {"status": status, "search": False}


def test_a_default_plan_that_searches_does_import_it(tmp_path):
    got = _run("default", tmp_path)
    assert got["search"] and got["status"] == "converged"
