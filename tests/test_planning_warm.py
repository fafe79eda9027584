"""``vgt.planning.warm.warm_up`` imports what a plan's paths import, up front.

Nothing compiles on first use (every planner kernel is Cython, ``vgt.kernels``,
compiled at install), but a new process's first plan still imports the search,
SciPy's optimisers and the QP solvers (about 0.4 s here): the warm-up pays that
before the timed work (the map engine runs it on every worker). Run in a new
process, so that no earlier test's import hides one.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CODE = """
import json, sys
before = "vgt.planning.physical.structured_search" in sys.modules
from vgt.planning.warm import warm_up
seconds = warm_up()
after = "vgt.planning.physical.structured_search" in sys.modules
print(json.dumps({"seconds": seconds, "before": before, "after": after}))
"""


def test_warm_up_imports_the_search():
    out = subprocess.run(
        [sys.executable, "-c", _CODE], cwd=ROOT, capture_output=True, text=True, timeout=600,
        check=True,
    )  # fmt: skip
    got = json.loads(out.stdout)
    assert got["seconds"] > 0.0
    assert not got["before"] and got["after"], got
