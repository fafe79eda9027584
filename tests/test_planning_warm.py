"""``vgt.planning.warm.warm_up`` runs the planners' paths without numba.

Every kernel a plan calls is Cython (``vgt.kernels``, compiled at install): the
warm-up, which plans and then takes each fallback path once (the step-by-step
line search, the QP assembled alone, the long chains' lifted QP), must not
import numba at all. Run in a new process, so that no earlier test's import hides one.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CODE = """
import json, sys
from vgt.planning.warm import warm_up
seconds = warm_up()
print(json.dumps({"seconds": seconds, "numba": "numba" in sys.modules,
                  "compiled": sorted(m for m in sys.modules if m.startswith("vgt.compiled"))}))
"""


def test_warm_up_plans_without_numba():
    out = subprocess.run(
        [sys.executable, "-c", _CODE], cwd=ROOT, capture_output=True, text=True, timeout=600,
        check=True,
    )  # fmt: skip
    got = json.loads(out.stdout)
    assert got["seconds"] > 0.0
    assert not got["numba"] and got["compiled"] == [], got
