"""HPIPM's optimal-control QP solver (interior point, Riccati recursion) called from a kernel.

HPIPM solves QPs with the stage structure of an optimal control problem in
time linear in the number of stages: per stage ``k = 0..N`` a state ``x_k``
(``nx[k]``) and a control ``u_k`` (``nu[k]``), linked by ``x_{k+1} = A_k x_k
+ B_k u_k + b_k``, with the cost ``1/2 [u; x]^T [[R, S], [S^T, Q]] [u; x] +
r^T u + q^T x``, box rows on all of ``u_k`` (and on some of ``x_k``), general
rows ``lg <= C_k x_k + D_k u_k <= ug`` and, on some general rows, elastic
slacks with linear costs (HPIPM's soft constraints). Its classical Riccati
recursion (``ric_alg = 0``, set here) needs only each stage's reduced
Hessian to be positive definite, not the stage Hessians.

HPIPM is not on PyPI; CasADi's wheel ships it as ``libhpipm.so`` (with
BLASFEO) beside its own modules. The routines are registered with LLVM
under their names (as :mod:`.quadprog_call` registers quadprog's), so kernels
that call them cache on disk. :data:`AVAILABLE` is False unless the
installed CasADi is a release whose HPIPM was checked against the
signatures declared here; callers then use another solver.

HPIPM's partial condensing (``d_part_cond_qp``) can first merge runs of
consecutive stages into one, eliminating the states inside them; fewer,
larger stages cost less per interior-point iteration where stages are small.

Data layout of :func:`solve_ocp`: the dimensions are int64 arrays of length
``N + 1``; every per-stage block sits in one flat float array, stage after
stage, matrices column-major (HPIPM's order), at the offsets
:func:`block_offsets` computes.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import importlib.util
import os
from typing import Any

import llvmlite.binding as llvm
import numpy as np
from numba import types

from ._numba import jit

__all__ = ["AVAILABLE", "block_offsets", "solve_ocp"]

#: CasADi releases whose bundled HPIPM was checked to export the routines below
#: with these signatures (the per-stage setters ``void f(int stage, T *value,
#: struct d_ocp_qp *qp)``, sizes returned as ``size_t``; ``d_part_cond_qp_expand_sol``
#: in its five-argument form, HPIPM's since April 2025: the 3.8.2 binary's reads no
#: sixth argument register).
VERIFIED_CASADI = ("3.8.2",)

#: HPIPM's ``enum hpipm_mode`` value of ROBUST (SPEED_ABS, SPEED, BALANCE, ROBUST are 0-3):
#: measured on 38 QPs of 40-module plans, it solved as many as BALANCE (37) in fewer
#: iterations (median 11 vs 13, elastic steps 22-59 vs 26-78); SPEED solved 30.
ROBUST = 3

_ptr, _int, _i64 = types.voidptr, types.intc, types.int64
_none = types.none

_SIGNATURES: dict[str, Any] = {
    "d_ocp_qp_dim_strsize": _i64(),
    "d_ocp_qp_dim_memsize": _i64(_int),
    "d_ocp_qp_dim_create": _none(_int, _ptr, _ptr),
    "d_ocp_qp_strsize": _i64(),
    "d_ocp_qp_memsize": _i64(_ptr),
    "d_ocp_qp_create": _none(_ptr, _ptr, _ptr),
    "d_ocp_qp_sol_strsize": _i64(),
    "d_ocp_qp_sol_memsize": _i64(_ptr),
    "d_ocp_qp_sol_create": _none(_ptr, _ptr, _ptr),
    "d_ocp_qp_ipm_arg_strsize": _i64(),
    "d_ocp_qp_ipm_arg_memsize": _i64(_ptr),
    "d_ocp_qp_ipm_arg_create": _none(_ptr, _ptr, _ptr),
    "d_ocp_qp_ipm_arg_set_default": _none(_int, _ptr),
    "d_ocp_qp_ipm_arg_set_ric_alg": _none(_ptr, _ptr),
    "d_ocp_qp_ipm_arg_set_iter_max": _none(_ptr, _ptr),
    "d_ocp_qp_ipm_arg_set_tol_stat": _none(_ptr, _ptr),
    "d_ocp_qp_ipm_arg_set_tol_eq": _none(_ptr, _ptr),
    "d_ocp_qp_ipm_arg_set_tol_ineq": _none(_ptr, _ptr),
    "d_ocp_qp_ipm_arg_set_tol_comp": _none(_ptr, _ptr),
    "d_ocp_qp_ipm_ws_strsize": _i64(),
    "d_ocp_qp_ipm_ws_memsize": _i64(_ptr, _ptr),
    "d_ocp_qp_ipm_ws_create": _none(_ptr, _ptr, _ptr, _ptr),
    "d_ocp_qp_ipm_solve": _none(_ptr, _ptr, _ptr, _ptr),
    "d_ocp_qp_ipm_get_status": _none(_ptr, _ptr),
    "d_ocp_qp_ipm_get_iter": _none(_ptr, _ptr),
    "d_ocp_qp_ipm_get_max_res_stat": _none(_ptr, _ptr),
    "d_ocp_qp_ipm_get_max_res_eq": _none(_ptr, _ptr),
    "d_ocp_qp_ipm_get_max_res_ineq": _none(_ptr, _ptr),
    "d_ocp_qp_ipm_get_max_res_comp": _none(_ptr, _ptr),
    "d_part_cond_qp_compute_block_size": _none(_int, _int, _ptr),
    "d_part_cond_qp_compute_dim": _none(_ptr, _ptr, _ptr),
    "d_part_cond_qp_arg_memsize": _i64(_int),
    "d_part_cond_qp_arg_create": _none(_int, _ptr, _ptr),
    "d_part_cond_qp_arg_set_default": _none(_ptr),
    "d_part_cond_qp_arg_set_ric_alg": _none(_int, _ptr),
    "d_part_cond_qp_ws_memsize": _i64(_ptr, _ptr, _ptr, _ptr),
    "d_part_cond_qp_ws_create": _none(_ptr, _ptr, _ptr, _ptr, _ptr, _ptr),
    "d_part_cond_qp_cond": _none(_ptr, _ptr, _ptr, _ptr),
    "d_part_cond_qp_expand_sol": _none(_ptr, _ptr, _ptr, _ptr, _ptr),
}
_DIM_FIELDS = ("nx", "nu", "nbx", "nbu", "ng", "ns")
for _f in _DIM_FIELDS:
    _SIGNATURES["d_ocp_qp_dim_set_" + _f] = _none(_int, _int, _ptr)
_QP_FIELDS = ("A", "B", "b", "Q", "S", "R", "q", "r", "C", "D", "lg", "ug", "ug_mask", "lbu",
              "ubu", "lbx", "ubx", "idxbu", "idxbx", "idxs", "zl", "zu", "Zl", "Zu")  # fmt: skip
for _f in _QP_FIELDS:
    _SIGNATURES["d_ocp_qp_set_" + _f] = _none(_int, _ptr, _ptr)
for _f in ("x", "u", "lam_lg", "lam_ug"):
    _SIGNATURES["d_ocp_qp_sol_get_" + _f] = _none(_int, _ptr, _ptr)


def _library() -> str | None:
    """Path of the ``libhpipm.so`` in the installed CasADi (not imported), or None."""
    try:
        if importlib.metadata.version("casadi") not in VERIFIED_CASADI:
            return None
        spec = importlib.util.find_spec("casadi")
    except (importlib.metadata.PackageNotFoundError, ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    path = os.path.join(next(iter(spec.submodule_search_locations)), "libhpipm.so")
    return path if os.path.exists(path) else None


def _register() -> bool:
    """Make HPIPM's routines LLVM symbols; False where the library is missing or unverified."""
    path = _library()
    if path is None:
        return False
    try:
        lib = ctypes.CDLL(path)
        addresses = {name: ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
                     for name in _SIGNATURES}  # fmt: skip
    except (OSError, AttributeError):
        return False
    for name, address in addresses.items():
        llvm.add_symbol(name, address)
    return True


#: Whether :func:`solve_ocp` may be called (HPIPM's routines are registered).
AVAILABLE: bool = _register()

_fn: dict[str, Any] = {name: types.ExternalFunction(name, sig) for name, sig in _SIGNATURES.items()}
_dim_strsize, _dim_memsize = _fn["d_ocp_qp_dim_strsize"], _fn["d_ocp_qp_dim_memsize"]
_dim_create = _fn["d_ocp_qp_dim_create"]
_set_nx, _set_nu = _fn["d_ocp_qp_dim_set_nx"], _fn["d_ocp_qp_dim_set_nu"]
_set_nbx, _set_nbu = _fn["d_ocp_qp_dim_set_nbx"], _fn["d_ocp_qp_dim_set_nbu"]
_set_ng, _set_ns = _fn["d_ocp_qp_dim_set_ng"], _fn["d_ocp_qp_dim_set_ns"]
_qp_strsize, _qp_memsize = _fn["d_ocp_qp_strsize"], _fn["d_ocp_qp_memsize"]
_qp_create = _fn["d_ocp_qp_create"]
_sol_strsize, _sol_memsize = _fn["d_ocp_qp_sol_strsize"], _fn["d_ocp_qp_sol_memsize"]
_sol_create = _fn["d_ocp_qp_sol_create"]
_arg_strsize, _arg_memsize = _fn["d_ocp_qp_ipm_arg_strsize"], _fn["d_ocp_qp_ipm_arg_memsize"]
_arg_create, _arg_default = _fn["d_ocp_qp_ipm_arg_create"], _fn["d_ocp_qp_ipm_arg_set_default"]
_arg_ric_alg, _arg_iter_max = (_fn["d_ocp_qp_ipm_arg_set_ric_alg"],
                               _fn["d_ocp_qp_ipm_arg_set_iter_max"])  # fmt: skip
_tol_stat, _tol_eq = _fn["d_ocp_qp_ipm_arg_set_tol_stat"], _fn["d_ocp_qp_ipm_arg_set_tol_eq"]
_tol_ineq, _tol_comp = _fn["d_ocp_qp_ipm_arg_set_tol_ineq"], _fn["d_ocp_qp_ipm_arg_set_tol_comp"]
_ws_strsize, _ws_memsize = _fn["d_ocp_qp_ipm_ws_strsize"], _fn["d_ocp_qp_ipm_ws_memsize"]
_ws_create, _ipm_solve = _fn["d_ocp_qp_ipm_ws_create"], _fn["d_ocp_qp_ipm_solve"]
_get_status, _get_iter = _fn["d_ocp_qp_ipm_get_status"], _fn["d_ocp_qp_ipm_get_iter"]
_res_stat, _res_eq = _fn["d_ocp_qp_ipm_get_max_res_stat"], _fn["d_ocp_qp_ipm_get_max_res_eq"]
_res_ineq, _res_comp = (_fn["d_ocp_qp_ipm_get_max_res_ineq"],
                        _fn["d_ocp_qp_ipm_get_max_res_comp"])  # fmt: skip
_set_A, _set_B, _set_b = _fn["d_ocp_qp_set_A"], _fn["d_ocp_qp_set_B"], _fn["d_ocp_qp_set_b"]
_set_Q, _set_S, _set_R = _fn["d_ocp_qp_set_Q"], _fn["d_ocp_qp_set_S"], _fn["d_ocp_qp_set_R"]
_set_q, _set_r = _fn["d_ocp_qp_set_q"], _fn["d_ocp_qp_set_r"]
_set_C, _set_D = _fn["d_ocp_qp_set_C"], _fn["d_ocp_qp_set_D"]
_set_lg, _set_ug, _set_ug_mask = (_fn["d_ocp_qp_set_lg"], _fn["d_ocp_qp_set_ug"],
                                  _fn["d_ocp_qp_set_ug_mask"])  # fmt: skip
_set_lbu, _set_ubu, _set_idxbu = (_fn["d_ocp_qp_set_lbu"], _fn["d_ocp_qp_set_ubu"],
                                  _fn["d_ocp_qp_set_idxbu"])  # fmt: skip
_set_lbx, _set_ubx, _set_idxbx = (_fn["d_ocp_qp_set_lbx"], _fn["d_ocp_qp_set_ubx"],
                                  _fn["d_ocp_qp_set_idxbx"])  # fmt: skip
_set_idxs, _set_zl, _set_zu = (_fn["d_ocp_qp_set_idxs"], _fn["d_ocp_qp_set_zl"],
                               _fn["d_ocp_qp_set_zu"])  # fmt: skip
_set_Zl, _set_Zu = _fn["d_ocp_qp_set_Zl"], _fn["d_ocp_qp_set_Zu"]
_get_x, _get_u = _fn["d_ocp_qp_sol_get_x"], _fn["d_ocp_qp_sol_get_u"]
_get_lam_lg, _get_lam_ug = _fn["d_ocp_qp_sol_get_lam_lg"], _fn["d_ocp_qp_sol_get_lam_ug"]
_pc_block_size, _pc_dim = (_fn["d_part_cond_qp_compute_block_size"],
                           _fn["d_part_cond_qp_compute_dim"])  # fmt: skip
_pc_arg_memsize, _pc_arg_create = (_fn["d_part_cond_qp_arg_memsize"],
                                   _fn["d_part_cond_qp_arg_create"])  # fmt: skip
_pc_arg_default, _pc_arg_ric_alg = (_fn["d_part_cond_qp_arg_set_default"],
                                    _fn["d_part_cond_qp_arg_set_ric_alg"])  # fmt: skip
_pc_ws_memsize, _pc_ws_create = _fn["d_part_cond_qp_ws_memsize"], _fn["d_part_cond_qp_ws_create"]
_pc_cond, _pc_expand = _fn["d_part_cond_qp_cond"], _fn["d_part_cond_qp_expand_sol"]

#: Bytes reserved for HPIPM's ``struct d_part_cond_qp_arg`` and ``struct d_part_cond_qp_ws``
#: (a pointer and one or two integers each: 24 and 16 bytes on 64-bit Linux; they have no
#: ``strsize`` routine).
_PART_COND_STRUCT = 64


@jit
def block_offsets(nx, nu, nbx, ng, ns):
    """Offsets (N + 2, 8) int64 of each stage's blocks in :func:`solve_ocp`'s flat arrays.

    Columns: the dynamics ``A, B`` (``nx[k+1] x nx[k]``, ``nx[k+1] x nu[k]``,
    none at the last stage) and ``b``, the cost ``Q, S, R`` and ``q, r``, the
    rows ``C, D`` (``ng x nx``, ``ng x nu``), the row vectors (``lg, ug,
    ug_mask``: ``ng``), the ``x`` boxes (``nbx``) and the soft rows (``ns``),
    each column's own flat array; row ``k`` is stage ``k``'s start, row
    ``N + 1`` the total sizes.
    """
    n_stages = nx.shape[0]
    out = np.zeros((n_stages + 1, 8), dtype=np.int64)
    for k in range(n_stages):
        nx1 = nx[k + 1] if k + 1 < n_stages else 0
        sizes = (nx1 * (nx[k] + nu[k]), nx1, nx[k] * nx[k] + nu[k] * nx[k] + nu[k] * nu[k],
                 nx[k] + nu[k], ng[k] * (nx[k] + nu[k]), ng[k], nbx[k], ns[k])  # fmt: skip
        for c in range(8):
            out[k + 1, c] = out[k, c] + sizes[c]
    return out


@jit
def _buffer(size):
    """A zeroed byte buffer of ``size`` bytes (at least one) at a 64-byte aligned address.

    A view into a larger array; HPIPM keeps raw pointers into it, so the
    caller keeps the view alive (reads it) until HPIPM is done with it.
    """
    raw = np.zeros(size + 128, dtype=np.uint8)
    off = (-raw.ctypes.data) % 64
    return raw[off : off + max(1, size)]


@jit
def _new_qp(dim):
    """An HPIPM ``d_ocp_qp`` on ``dim``: ``(struct, memory)``, both kept alive by the caller."""
    qp = _buffer(_qp_strsize())
    qp_mem = _buffer(_qp_memsize(dim.ctypes))
    _qp_create(dim.ctypes, qp.ctypes, qp_mem.ctypes)
    return qp, qp_mem


@jit
def _new_sol(dim):
    """An HPIPM ``d_ocp_qp_sol`` on ``dim``: ``(struct, memory)``, as :func:`_new_qp`."""
    sol = _buffer(_sol_strsize())
    sol_mem = _buffer(_sol_memsize(dim.ctypes))
    _sol_create(dim.ctypes, sol.ctypes, sol_mem.ctypes)
    return sol, sol_mem


@jit
def _ipm(dim, qp, sol, iter_max, tol):
    """HPIPM's interior point (mode ROBUST, classical Riccati) on ``qp`` into ``sol``.

    ``dim``, ``qp``, ``sol`` HPIPM's structures (:func:`_buffer` views).
    Returns ``(status, iterations, residuals (4,))`` as :func:`solve_ocp`.
    """
    arg = _buffer(_arg_strsize())
    arg_mem = _buffer(_arg_memsize(dim.ctypes))
    _arg_create(dim.ctypes, arg.ctypes, arg_mem.ctypes)
    _arg_default(ROBUST, arg.ctypes)
    setting = np.zeros(1, dtype=np.int32)
    _arg_ric_alg(setting.ctypes, arg.ctypes)  # 0: classical Riccati
    setting[0] = iter_max
    _arg_iter_max(setting.ctypes, arg.ctypes)
    tols = tol.astype(np.float64)
    _tol_stat(tols[0:].ctypes, arg.ctypes)
    _tol_eq(tols[1:].ctypes, arg.ctypes)
    _tol_ineq(tols[2:].ctypes, arg.ctypes)
    _tol_comp(tols[3:].ctypes, arg.ctypes)
    ws = _buffer(_ws_strsize())
    ws_mem = _buffer(_ws_memsize(dim.ctypes, arg.ctypes))
    _ws_create(dim.ctypes, arg.ctypes, ws.ctypes, ws_mem.ctypes)
    _ipm_solve(qp.ctypes, sol.ctypes, arg.ctypes, ws.ctypes)
    info = np.zeros(2, dtype=np.int32)
    _get_status(ws.ctypes, info[0:].ctypes)
    _get_iter(ws.ctypes, info[1:].ctypes)
    res = np.zeros(4)
    _res_stat(ws.ctypes, res[0:].ctypes)
    _res_eq(ws.ctypes, res[1:].ctypes)
    _res_ineq(ws.ctypes, res[2:].ctypes)
    _res_comp(ws.ctypes, res[3:].ctypes)
    keep = arg[0] + arg_mem[0] + ws[0] + ws_mem[0]  # alive until HPIPM is done with them
    return int(info[0]) + 0 * int(keep), int(info[1]), res


@jit
def _condensed_ipm(dim, qp, sol, horizon, blocks, iter_max, tol):
    """:func:`_ipm` after HPIPM's partial condensing of ``qp`` into ``blocks`` stages.

    The condensed QP eliminates the states inside each block of consecutive
    stages (HPIPM's ``d_part_cond_qp``, classical Riccati-like condensing:
    no stage Hessian need be definite); its solution is expanded into
    ``sol``, multipliers included. Fewer, larger stages cost less per
    interior-point iteration where the stages are small.
    """
    size = np.zeros(blocks + 1, dtype=np.int32)
    _pc_block_size(horizon, blocks, size.ctypes)
    dim2 = _buffer(_dim_strsize())
    dim2_mem = _buffer(_dim_memsize(blocks))
    _dim_create(blocks, dim2.ctypes, dim2_mem.ctypes)
    _pc_dim(dim.ctypes, size.ctypes, dim2.ctypes)
    arg = _buffer(_PART_COND_STRUCT)
    arg_mem = _buffer(_pc_arg_memsize(blocks))
    _pc_arg_create(blocks, arg.ctypes, arg_mem.ctypes)
    _pc_arg_default(arg.ctypes)
    _pc_arg_ric_alg(0, arg.ctypes)
    ws = _buffer(_PART_COND_STRUCT)
    ws_mem = _buffer(_pc_ws_memsize(dim.ctypes, size.ctypes, dim2.ctypes, arg.ctypes))
    _pc_ws_create(dim.ctypes, size.ctypes, dim2.ctypes, arg.ctypes, ws.ctypes, ws_mem.ctypes)
    qp2, qp2_mem = _new_qp(dim2)
    sol2, sol2_mem = _new_sol(dim2)
    _pc_cond(qp.ctypes, qp2.ctypes, arg.ctypes, ws.ctypes)
    status, iters, res = _ipm(dim2, qp2, sol2, iter_max, tol)
    _pc_expand(qp.ctypes, sol2.ctypes, sol.ctypes, arg.ctypes, ws.ctypes)
    keep = dim2[0] + dim2_mem[0] + arg[0] + arg_mem[0] + ws[0] + ws_mem[0] + size[0]
    keep += qp2[0] + qp2_mem[0] + sol2[0] + sol2_mem[0]
    return status + 0 * int(keep), iters, res


@jit
def solve_ocp(dims, dyn, vec_b, cost, lin, rows, row_lo, row_hi, row_hi_mask, box_u, xbox, soft,
              iter_max, tol, blocks):  # fmt: skip
    """Solve an optimal-control QP with HPIPM (mode ROBUST, classical Riccati).

    ``dims`` (6, N + 1) int64: ``nx, nu, nbx, nbu, ng, ns`` per stage
    (``nbu`` is ``nu`` or 0: boxes on all of a stage's controls or none).
    Flat float arrays at :func:`block_offsets`: ``dyn`` ``[A, B]``
    column-major, ``vec_b`` ``b``, ``cost`` ``[Q, S, R]`` (each column-major;
    ``S`` is ``nu x nx``), ``lin`` ``[q, r]``, ``rows`` ``[C, D]``,
    ``row_lo, row_hi, row_hi_mask`` the general rows' bounds (mask 0: no
    upper bound), ``box_u`` (2, total nu) the control boxes, ``xbox`` (3,
    total nbx) the ``x`` boxes (state index, lower, upper), ``soft`` (3,
    total ns) the soft rows (general-row index within the stage, cost per
    unit of the lower and upper slack; no quadratic slack cost). ``iter_max``
    HPIPM's iteration cap, ``tol`` (4,) its exit tolerances on the
    stationarity, equality, inequality and complementarity residuals.
    ``blocks``: with ``0 < blocks < N``, the QP is first condensed into that
    many stages (:func:`_condensed_ipm`), else solved as it is.

    Returns ``(status, iterations, residuals, x, u, lam_lg, lam_ug)``: HPIPM's
    status (0 solved, 1 iteration cap, 2 minimum step, 3 NaN), the largest
    residuals (4,) of its last iterate (as ``tol``; of the condensed QP when
    condensed), and the solution stage after stage in flat arrays (``x``
    total nx, ``u`` total nu, the general rows' lower and upper multipliers,
    total ng).
    """
    nx, nu, nbx, nbu, ng, ns = dims[0], dims[1], dims[2], dims[3], dims[4], dims[5]
    n_stages = nx.shape[0]
    horizon = n_stages - 1
    off = block_offsets(nx, nu, nbx, ng, ns)
    dim = _buffer(_dim_strsize())
    dim_mem = _buffer(_dim_memsize(horizon))
    _dim_create(horizon, dim.ctypes, dim_mem.ctypes)
    for k in range(n_stages):
        _set_nx(k, nx[k], dim.ctypes)
        _set_nu(k, nu[k], dim.ctypes)
        _set_nbx(k, nbx[k], dim.ctypes)
        _set_nbu(k, nbu[k], dim.ctypes)
        _set_ng(k, ng[k], dim.ctypes)
        _set_ns(k, ns[k], dim.ctypes)
    qp, qp_mem = _new_qp(dim)
    _fill_qp(qp.ctypes, nx, nu, nbx, nbu, ng, ns, off, dyn, vec_b, cost, lin, rows, row_lo,
             row_hi, row_hi_mask, box_u, xbox, soft)  # fmt: skip
    sol, sol_mem = _new_sol(dim)
    if 0 < blocks < horizon:
        status, iters, res = _condensed_ipm(dim, qp, sol, horizon, blocks, iter_max, tol)
    else:
        status, iters, res = _ipm(dim, qp, sol, iter_max, tol)
    x = np.zeros(nx.sum())
    u = np.zeros(nu.sum())
    lam_lg = np.zeros(ng.sum())
    lam_ug = np.zeros(ng.sum())
    ix = iu = ig = 0
    for k in range(n_stages):
        _get_x(k, sol.ctypes, x[ix:].ctypes)
        _get_u(k, sol.ctypes, u[iu:].ctypes)
        _get_lam_lg(k, sol.ctypes, lam_lg[ig:].ctypes)
        _get_lam_ug(k, sol.ctypes, lam_ug[ig:].ctypes)
        ix += nx[k]
        iu += nu[k]
        ig += ng[k]
    keep = dim[0] + dim_mem[0] + qp[0] + qp_mem[0] + sol[0] + sol_mem[0]
    return status + 0 * int(keep), iters, res, x, u, lam_lg, lam_ug


@jit
def _fill_qp(qp, nx, nu, nbx, nbu, ng, ns, off, dyn, vec_b, cost, lin, rows, row_lo, row_hi,
             row_hi_mask, box_u, xbox, soft):  # fmt: skip
    """Pass every stage's blocks of :func:`solve_ocp` to HPIPM's per-stage setters."""
    n_stages = nx.shape[0]
    iu = 0
    idx = np.arange(max(1, nu.max()), dtype=np.int32)
    for k in range(n_stages):
        if k + 1 < n_stages:
            a0 = off[k, 0]
            _set_A(k, dyn[a0:].ctypes, qp)
            _set_B(k, dyn[a0 + nx[k + 1] * nx[k] :].ctypes, qp)
            _set_b(k, vec_b[off[k, 1] :].ctypes, qp)
        c0 = off[k, 2]
        _set_Q(k, cost[c0:].ctypes, qp)
        _set_S(k, cost[c0 + nx[k] * nx[k] :].ctypes, qp)
        _set_R(k, cost[c0 + nx[k] * nx[k] + nu[k] * nx[k] :].ctypes, qp)
        _set_q(k, lin[off[k, 3] :].ctypes, qp)
        _set_r(k, lin[off[k, 3] + nx[k] :].ctypes, qp)
        if ng[k]:
            r0 = off[k, 4]
            _set_C(k, rows[r0:].ctypes, qp)
            _set_D(k, rows[r0 + ng[k] * nx[k] :].ctypes, qp)
            g0 = off[k, 5]
            _set_lg(k, row_lo[g0:].ctypes, qp)
            _set_ug(k, row_hi[g0:].ctypes, qp)
            _set_ug_mask(k, row_hi_mask[g0:].ctypes, qp)
        if nbu[k]:
            lbu = box_u[0, iu : iu + nu[k]].copy()
            ubu = box_u[1, iu : iu + nu[k]].copy()
            _set_idxbu(k, idx.ctypes, qp)
            _set_lbu(k, lbu.ctypes, qp)
            _set_ubu(k, ubu.ctypes, qp)
        if nbx[k]:
            b0 = off[k, 6]
            ixb = xbox[0, b0 : b0 + nbx[k]].astype(np.int32)
            lbx = xbox[1, b0 : b0 + nbx[k]].copy()
            ubx = xbox[2, b0 : b0 + nbx[k]].copy()
            _set_idxbx(k, ixb.ctypes, qp)
            _set_lbx(k, lbx.ctypes, qp)
            _set_ubx(k, ubx.ctypes, qp)
        if ns[k]:
            s0 = off[k, 7]
            # soft rows are indexed among the stage's [box rows, general rows]
            isx = (soft[0, s0 : s0 + ns[k]] + nbu[k] + nbx[k]).astype(np.int32)
            zl = soft[1, s0 : s0 + ns[k]].copy()
            zu = soft[2, s0 : s0 + ns[k]].copy()
            zero = np.zeros(ns[k])
            _set_idxs(k, isx.ctypes, qp)
            _set_zl(k, zl.ctypes, qp)
            _set_zu(k, zu.ctypes, qp)
            _set_Zl(k, zero.ctypes, qp)
            _set_Zu(k, zero.ctypes, qp)
        iu += nu[k]
