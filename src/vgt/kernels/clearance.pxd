# The cdef core of clearance.pyx that other kernels (chain_point, sqp_terms, lifted) call: one
# definition each. Obstacles packed (kinds int64 (k,), params (k, PARAM_SIZE)); members
# (m, 2) joint indices, member_module (m,); outputs are overwritten.
from libc.stdint cimport int64_t

# the member x obstacle pairs closer than within, into pairs (cap, 2), dist (cap,), ga, gb
# (cap, 3), cap >= k m; returns their count r (rows r.. untouched); MemoryError if scratch fails
cdef Py_ssize_t _screen_pairs(const double[:, ::1] points, const int64_t[:, ::1] member_index,
                              const int64_t[::1] member_module, const double[:, ::1] nodes,
                              const int64_t[::1] kinds, const double[:, ::1] params,
                              const double[:, ::1] ob_centre, const double[::1] ob_radius,
                              double within, int64_t[:, ::1] pairs, double[::1] dist,
                              double[:, ::1] ga, double[:, ::1] gb) except -1
# h6: 6 x 6 row-major; a, b, ga, gb (3,); par the obstacle's parameter row
cdef void _pair_hessian(const double* a, const double* b, const double* ga, const double* gb,
                        int64_t kind, const double* par, double h, double* h6) noexcept nogil
# blk: 3 x 3 row-major, mu (3,); returns the joint's module (-1: blk untouched)
cdef int64_t _own_block(int64_t idx, const double* mu, Py_ssize_t n,
                        const double[:, :, ::1] parent, const double[:, :, :, :, ::1] d2g,
                        const double[:, :, :, :, ::1] d2h, const int64_t[::1] local,
                        double* blk) noexcept nogil
# world (3n, 3n) and jab (2r, 3, 3n) of the r pairs (ia, ib, obs, w (r,), ga, gb (r, 3));
# takes the GIL for its scratch arrays
cdef int _clearance_world(const double[:, ::1] points, const int64_t[::1] ia,
                          const int64_t[::1] ib, const int64_t[::1] obs, const double[:, ::1] ga,
                          const double[:, ::1] gb, const double[::1] w, const int64_t[::1] kinds,
                          const double[:, ::1] params, double h, const double[:, ::1] nodes,
                          const double[:, :, ::1] parent, const double[:, :, ::1] w_pos,
                          const double[:, :, ::1] w_rot, const double[:, :, :, ::1] dg,
                          const double[:, :, :, ::1] dh, const double[:, :, :, :, ::1] d2g,
                          const double[:, :, :, :, ::1] d2h, const int64_t[::1] level,
                          const int64_t[::1] local, double[:, ::1] world,
                          double[:, :, ::1] jab) except -1
# world += (3n, 3n) and jab (2r, 3, 3n) of the self pairs as half-pairs: the r = 2 s half-pairs
# (ia, ib, ga, gb (r, 3), w (r,)) are every pair's member a (first s), then its member b, each
# with its two ends and their gradients ((1-s) u, s u; -(1-t) u, -t u) and the pair's weight;
# the 12 x 12 segment-distance Hessian by central differences of step h
cdef int _self_world(const double[:, ::1] points, const int64_t[::1] ia, const int64_t[::1] ib,
                     const double[:, ::1] ga, const double[:, ::1] gb, const double[::1] w,
                     double h, const double[:, ::1] nodes, const double[:, :, ::1] parent,
                     const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                     const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                     const double[:, :, :, :, ::1] d2g, const double[:, :, :, :, ::1] d2h,
                     const int64_t[::1] level, const int64_t[::1] local, double[:, ::1] world,
                     double[:, :, ::1] jab) except -1
