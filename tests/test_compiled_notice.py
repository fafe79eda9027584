"""The one-line notice before numba first compiles the kernels on a machine."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from vgt.compiled._numba import FIRST_COMPILE_NOTICE


def _run(code: str, cache: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache}
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600
    )


@pytest.mark.slow  # it compiles every kernel of a plan into an empty cache: about a minute
def test_the_first_compile_is_announced_once_on_stderr(tmp_path):
    cache = str(tmp_path)
    # importing kernels into an empty cache announces the compile; nothing was compiled
    # in that process, so it leaves no marker and the next import announces it again
    for _ in range(2):
        first = _run("import vgt.compiled.kinematics", cache)
        assert first.returncode == 0, first.stderr
        assert first.stderr.strip().splitlines() == [FIRST_COMPILE_NOTICE]
    # a kernel's first call compiles it: announced, then marked, then silent
    plan = (
        "import numpy as np; from vgt.compiled import sqp_terms; "
        "sqp_terms.trust_box(np.zeros(3), 0.1)"
    )
    assert FIRST_COMPILE_NOTICE in _run(plan, cache).stderr
    assert _run("import vgt.compiled.kinematics", cache).stderr == ""
