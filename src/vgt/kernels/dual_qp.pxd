# The cdef core of dual_qp.pyx that other kernels (sqp_terms.pyx) call.
from libc.stdint cimport int64_t

# Status codes (as dual_qp.SOLVED, INFEASIBLE, NOT_CONVEX, ITERATION_LIMIT); -1: out of memory.
cdef enum:
    QP_SOLVED = 0
    QP_INFEASIBLE = 1
    QP_NOT_CONVEX = 2
    QP_ITERATION_LIMIT = 3

# Minimise 1/2 x^T G x - a^T x s.t. ct x >= b (first meq rows equal): x (n,) and lagr (m,)
# written (zeroed first); returns the status (-1 when its workspace cannot be allocated).
cdef int _solve(const double[:, ::1] G, const double[::1] a, const double[:, ::1] ct,
                const double[::1] b, Py_ssize_t meq, double[::1] x,
                double[::1] lagr) noexcept nogil
