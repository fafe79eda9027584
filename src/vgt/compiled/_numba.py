"""The one numba configuration of the compiled kernels."""

from __future__ import annotations

from typing import Any

import numba

__all__ = ["jit"]

#: Every kernel: nopython, cached on disk, no fast-math (results match numpy's to rounding).
jit: Any = numba.njit(cache=True, nogil=True, fastmath=False)
