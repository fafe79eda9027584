"""quadprog's Goldfarb-Idnani routine (its C function ``qpgen2_``) called from inside a kernel.

quadprog's Python ``solve_qp`` copies its inputs into Fortran order,
allocates the routine's work arrays and wraps the outputs: about 10 us a
call, a sixth of an SQP iteration's QP on short chains. :func:`solve_qp`
calls the same compiled routine of quadprog's own extension module (the
same machine code, so the same result to the last bit) from a kernel. The
routine's address is made known to LLVM under its symbol name, so kernels
that call it stay cached on disk (the name, not the address, is compiled
in); it is registered on import, before any such kernel is loaded.

:data:`AVAILABLE` is False where the installed quadprog is not a release
whose ``qpgen2_`` is known to have the signature declared here: callers
then use ``quadprog.solve_qp``.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
from typing import Any

import llvmlite.binding as llvm
import numpy as np
import quadprog
from numba import types

from ._numba import jit

__all__ = ["AVAILABLE", "solve_qp"]

#: quadprog releases checked to export ``int qpgen2_(double *G, double *a, int n, double *x,
#: double *lagr, double *crval, double *C, double *b, int m, int meq, int *iact, int *nact,
#: int *iter, double *work, int factorized)`` (the status returned, 0 for solved).
VERIFIED_VERSIONS = ("0.1.14",)


def _register_qpgen2() -> bool:
    """Make ``qpgen2_`` of quadprog's extension module an LLVM symbol; False where it cannot."""
    try:
        if importlib.metadata.version("quadprog") not in VERIFIED_VERSIONS:
            return False
        routine = ctypes.CDLL(quadprog.__file__).qpgen2_
    except (OSError, AttributeError, TypeError, importlib.metadata.PackageNotFoundError):
        return False
    llvm.add_symbol("qpgen2_", ctypes.cast(routine, ctypes.c_void_p).value)
    return True


#: Whether :func:`solve_qp` may be called (quadprog's routine is registered).
AVAILABLE: bool = _register_qpgen2()

_ptr, _int = types.voidptr, types.intc
_qpgen2: Any = types.ExternalFunction(
    "qpgen2_",
    _int(_ptr, _ptr, _int, _ptr, _ptr, _ptr, _ptr, _ptr, _int, _int, _ptr, _ptr, _ptr, _ptr, _int),
)


@jit
def solve_qp(G, a, ct, b, meq):
    """``quadprog.solve_qp(G, a, ct.T, b, meq)``'s solution and multipliers, and its status.

    Minimises ``1/2 x^T G x - a^T x`` subject to ``ct x >= b``, the first
    ``meq`` rows as equalities. ``G`` (n, n) positive definite, ``a`` (n,),
    ``ct`` (m, n) (the transpose of quadprog's ``C``), ``b`` (m,); the inputs
    are not changed. Only where :data:`AVAILABLE`.

    Returns ``(status, x (n,), lagrangian (m,))``; status as quadprog's: 0
    solved, 1 constraints inconsistent, 2 ``G`` not positive definite (then
    ``x`` and the multipliers are meaningless).
    """
    n, m = G.shape[0], ct.shape[0]
    g_fortran = G.T.copy()  # row-major G^T: G in the column-major order the routine reads
    c_fortran = ct.copy()  # row-major C^T: C column-major
    a_work, b_work = a.copy(), b.copy()
    x = np.zeros(n)
    lagr = np.zeros(m)
    crval = np.zeros(1)
    iact = np.zeros(m, dtype=np.int32)
    nact = np.zeros(1, dtype=np.int32)
    iters = np.zeros(2, dtype=np.int32)
    r = min(n, m)
    work = np.zeros(2 * n + 2 * m + r * (r + 5) // 2)  # the size quadprog's solve_qp allocates
    status = _qpgen2(
        g_fortran.ctypes, a_work.ctypes, n, x.ctypes, lagr.ctypes, crval.ctypes,
        c_fortran.ctypes, b_work.ctypes, m, meq, iact.ctypes, nact.ctypes, iters.ctypes,
        work.ctypes, 0,
    )  # fmt: skip
    return status, x, lagr
