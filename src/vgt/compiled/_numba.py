"""The one numba configuration of the compiled kernels, and the notice of their first compile.

numba compiles a kernel on its first call and caches it on disk. A machine's
first use of these kernels therefore spends up to a minute compiling, silently
(plans no longer call them: they run on ``vgt.kernels``); so
the first import of this module on a machine (more exactly: while no marker of
an earlier, finished run sits beside numba's cache) prints one line on stderr
saying what is compiled and for about how long, and the marker is written when
a process exits that has compiled (or loaded) any of the kernels. The marker is
keyed by numba's version and the kernel sources' sizes and modification times,
as numba's own cache is, so an upgrade or an edit announces its recompile too.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import sys
from pathlib import Path
from typing import Any

import numba

__all__ = ["FIRST_COMPILE_NOTICE", "compile_marker", "jit"]

#: Every kernel: nopython, cached on disk, no fast-math (results match numpy's to rounding).
jit: Any = numba.njit(cache=True, nogil=True, fastmath=False)

#: The line printed on stderr before the kernels are first compiled on a machine.
FIRST_COMPILE_NOTICE = (
    "vgt: compiling the planner's numba kernels on first use (about a minute on 2 cores; "
    "once: they are cached on disk)"
)


def compile_marker() -> Path:
    """The marker file of a finished compile of this version of the kernels.

    Beside numba's cache: in ``NUMBA_CACHE_DIR`` when it is set, else in this
    package's ``__pycache__`` when it is writable, else in the user's cache
    folder (``$XDG_CACHE_HOME/vgt`` or ``~/.cache/vgt``).
    """
    here = Path(__file__).resolve().parent
    key = hashlib.sha256(f"{numba.__version__} {sys.version}".encode())
    for src in sorted(here.glob("*.py")):
        st = src.stat()
        key.update(f"{src.name} {st.st_size} {st.st_mtime_ns}".encode())
    name = f"vgt-kernels-{key.hexdigest()[:16]}.compiled"
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / name
    pycache = here / "__pycache__"
    if os.access(pycache if pycache.exists() else here, os.W_OK):
        return pycache / name
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "vgt" / name


def _announce_first_compile() -> None:
    marker = compile_marker()
    if marker.exists():
        return
    print(FIRST_COMPILE_NOTICE, file=sys.stderr, flush=True)

    def mark() -> None:
        # plans call none of these kernels now (they run on vgt.kernels): a process that
        # compiled (or loaded) any of them marks the cache
        modules = [m for name, m in list(sys.modules.items()) if name.startswith(__package__ + ".")]
        if not any(getattr(obj, "signatures", None) for m in modules for obj in vars(m).values()):
            return  # no kernel was compiled in this process
        try:
            marker.parent.mkdir(parents=True, exist_ok=True)
            marker.touch()
        except OSError:  # a read-only cache: the notice shows again next time, nothing worse
            pass

    atexit.register(mark)


_announce_first_compile()
