# The cdef cores of self_clearance.pyx that other kernels call (chain_point, detour): one
# definition each. Their inputs are not checked (the def functions check them first).
from libc.stdint cimport int64_t

# the least surface distance of the self pairs of members ends (m, 2) (rows into points (J, 3))
# of modules member_module (m,) if it is below limit, else limit (limit = +inf: always the
# least); its members into best[0] < best[1] (-1, -1 without such pairs); MemoryError if
# scratch fails
cdef double _self_minimum(const double[:, ::1] points, const int64_t[:, ::1] ends,
                          const int64_t[::1] member_module, double radius, double limit,
                          Py_ssize_t* best) except? -2.0
# takes the GIL and returns the arrays of the def self_pairs (pairs (r, 2), distance (r,),
# st (r, 2), unit (r, 3))
cdef tuple _self_pairs(const double[:, ::1] points, const int64_t[:, ::1] ends,
                       const int64_t[::1] member_module, double radius, double within)
# distance of segments a0-a1 and b0-b1 (3,) each; st (2,) gets (s, t), u (3,) the unit vector
# from the closest point on b to that on a
cdef double _segments(const double* a0, const double* a1, const double* b0, const double* b1,
                      double* st, double* u) noexcept nogil
