# The cdef core of chain_terms.pyx that other kernels (clearance, chain_point, sqp_terms, lifted)
# call: one definition each. Shapes: n modules, J joints, r rows/terms; outputs are overwritten.
from libc.stdint cimport int64_t

# w_pos, w_rot (n, 3, 3) from parent, dtop, om_loc (n, 3, 3)
cdef void _frame_rates(const double[:, :, ::1] parent, const double[:, :, ::1] dtop,
                       const double[:, :, ::1] om_loc, double[:, :, ::1] w_pos,
                       double[:, :, ::1] w_rot) noexcept nogil
# jt, om, jn (3, 3n)
cdef void _tip_normal_jacobians(const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                                const double[:, ::1] nodes, const double[::1] tip,
                                const double[::1] normal, double[:, ::1] jt, double[:, ::1] om,
                                double[:, ::1] jn) noexcept nogil
# out: 3 x 3 row-major, world d p / d l_module of middle joint idx
cdef void _local_rate(int64_t idx, int64_t module, Py_ssize_t n, const double[:, :, ::1] parent,
                      const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                      double* out) noexcept nogil
# row (3n,) += grad (3,) . d p / d x of joint idx at p (3,)
cdef void _add_point_row(double* row, const double* p, const double* grad, int64_t idx,
                         const double[:, ::1] nodes, const double[:, :, ::1] parent,
                         const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                         const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                         const int64_t[::1] level, const int64_t[::1] local) noexcept nogil
# rows (r, 3n)
cdef void _pair_rows(const double[:, ::1] points, const int64_t[::1] ia, const double[:, ::1] ga,
                     const int64_t[::1] ib, const double[:, ::1] gb, const double[:, ::1] nodes,
                     const double[:, :, ::1] parent, const double[:, :, ::1] w_pos,
                     const double[:, :, ::1] w_rot, const double[:, :, :, ::1] dg,
                     const double[:, :, :, ::1] dh, const int64_t[::1] level,
                     const int64_t[::1] local, double[:, ::1] rows) noexcept nogil
# jac (r, 3, 3n) of the joints idx (r,)
cdef void _point_jacobians(const double[:, ::1] points, const int64_t[::1] idx,
                           const double[:, ::1] nodes, const double[:, :, ::1] parent,
                           const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                           const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                           const int64_t[::1] level, const int64_t[::1] local,
                           double[:, :, ::1] jac) noexcept nogil
# over the terms t < jacs.shape[0] (jacs (T, 3, 3n), pts, mus (T, 3), is_dir, levels (T,)):
# c (3, 3n), m_d2, q (n, 3), mm (n, 3, 3)
cdef void _term_sums(const double[:, ::1] omega, const double[:, ::1] nodes,
                     const double[:, :, ::1] jacs, const double[:, ::1] pts,
                     const unsigned char[::1] is_dir, const int64_t[::1] levels,
                     const double[:, ::1] mus, double[:, ::1] c, double[:, ::1] m_d2,
                     double[:, ::1] q, double[:, :, ::1] mm) noexcept nogil
# fills the first rows (tip, normal) of jacs (count, 3, 3n), pts, mus (count, 3); is_dir := 0 and
# levels := n on all count rows; returns the index t of the first unfilled row
cdef Py_ssize_t _tip_normal_terms(Py_ssize_t n, const double[::1] tip,
                                  const double[:, ::1] tip_jac, const double[::1] mu_t,
                                  const double[::1] normal, const double[:, ::1] normal_jac,
                                  const double[::1] mu_n, double[:, :, ::1] jacs,
                                  double[:, ::1] pts, unsigned char[::1] is_dir,
                                  int64_t[::1] levels, double[:, ::1] mus) noexcept nogil
# out: 3 x 3 row-major (not symmetrised)
cdef void _diagonal_block(Py_ssize_t j, const double[:, ::1] omega,
                          const double[:, :, ::1] parent, const double[:, :, :, ::1] d2top,
                          const double[:, :, :, ::1] domega, const double[:, ::1] m_d2,
                          const double[:, ::1] q, const double[:, :, ::1] mm,
                          double* out) noexcept nogil
# hess (3n, 3n); takes the GIL for its scratch arrays
cdef int _weighted_hessian(const double[:, ::1] omega, const double[:, ::1] nodes,
                           const double[:, :, ::1] parent, const double[:, :, :, ::1] d2top,
                           const double[:, :, :, ::1] domega, const double[:, :, ::1] jacs,
                           const double[:, ::1] pts, const unsigned char[::1] is_dir,
                           const int64_t[::1] levels, const double[:, ::1] mus,
                           double[:, ::1] hess) except -1

# the defs' argument checks (ValueError naming the argument): joint indices in [0, count); the
# shapes of a point's joints and module rates (n = nodes rows, J = 9 n + 3); returns n
cdef int _check_indices(str name, const int64_t[::1] idx, Py_ssize_t count) except -1
cdef Py_ssize_t _check_rates(const double[:, ::1] points, const double[:, ::1] nodes,
                             const double[:, :, ::1] parent, const double[:, :, ::1] w_pos,
                             const double[:, :, ::1] w_rot, const double[:, :, :, ::1] dg,
                             const double[:, :, :, ::1] dh, const int64_t[::1] level,
                             const int64_t[::1] local) except -1
