# The cdef core of sqp_terms.pyx that other kernels (lifted, polish) call: one definition each.
# Shapes: n modules, nv = 3 n actuators, r pairs; outputs are caller-provided and overwritten.
# The functions that may fail raise (numpy.linalg.LinAlgError, as numpy's lstsq), taking the GIL.
from libc.stdint cimport int64_t

# x[:n] := the minimum-norm least-squares solution of A z = b (LAPACK dgelsd, numpy's rcond),
# A (m, n) = a, or A = a^T with a (n, m) when transposed (no copy of a needed then); b (m,)
cdef int _min_norm_lstsq(const double[:, ::1] a, bint transposed, const double[::1] b,
                         double* x) except -1 nogil
# out[free] := the minimum-norm least-squares solution of (scale jac[:, free]) z = rhs, out 0
# elsewhere; jac (3, nv), free (nv,) with count (>= 1) nonzero entries, rhs (3,), out (nv,)
cdef int _free_lstsq(double[:, ::1] jac, const unsigned char[::1] free, Py_ssize_t count,
                     double scale, double[::1] rhs, double[::1] out) except -1
# the pairs whose weight counts (|w| > 1e-9 max |w|) into sel (>= r,); returns their count
cdef Py_ssize_t _selected_pairs(const double[::1] weights, int64_t[::1] sel) noexcept nogil
# ia, ib, obs (q,) int64, ga, gb (q, 3), w (q,) of the q = sel.shape[0] pairs sel
cdef void _weighted_pairs(const int64_t[::1] sel, const double[::1] weights,
                          const int64_t[:, ::1] pairs, const int64_t[:, ::1] members,
                          const double[:, ::1] pair_ga, const double[:, ::1] pair_gb,
                          int64_t[::1] ia, int64_t[::1] ib, int64_t[::1] obs,
                          double[:, ::1] ga, double[:, ::1] gb, double[::1] w) noexcept nogil
# rows t .. t + 2q of jacs (T, 3, 3n), pts, mus (T, 3), levels (T,) from jab (2q, 3, 3n)
cdef void _fill_pair_terms(double[:, :, ::1] jacs, double[:, ::1] pts, int64_t[::1] levels,
                           double[:, ::1] mus, Py_ssize_t t, const double[:, :, ::1] jab,
                           const double[:, ::1] points, const int64_t[::1] ia,
                           const int64_t[::1] ib, const double[:, ::1] ga,
                           const double[:, ::1] gb, const double[::1] w,
                           const int64_t[::1] level) noexcept nogil
# tip_w, normal_w (3,) and weights (r,) = (pairs.shape[0],) of qp_hessian's Lagrangian
cdef int _hessian_weights(const double[::1] g, const double[:, ::1] j_eq,
                          const double[:, ::1] j_in, const double[::1] mu_t,
                          const double[::1] mu_n, const double[::1] lam_eq,
                          const int64_t[:, ::1] prev_pairs, const double[::1] lam_in,
                          const int64_t[:, ::1] pairs, double length, bint hard,
                          const double[::1] ng, double[::1] tip_w, double[::1] normal_w,
                          double[::1] weights) except -1 nogil

# the linearisation at a point and what its Hessian needs (iteration_point's results:
# (lin, lam_eq, cache, refreshed, (h, mu_t, mu_n, d2top, domega, d2g, d2h, rates)), fresh arrays)
# on chain_point.pxd's tuples
cpdef tuple iteration_point(tuple values, object cache, double refresh_tol, tuple model,
                            tuple problem, object goal, object lam_eq, bint first, bint exact,
                            bint hard)
