# The cdef core of self_clearance.pyx that other kernels (chain_point) call: one definition. It
# takes the GIL and returns the arrays of the def self_pairs (pairs (r, 2), distance (r,),
# st (r, 2), unit (r, 3)); its inputs are not checked (the def checks them first).
from libc.stdint cimport int64_t

cdef tuple _self_pairs(const double[:, ::1] points, const int64_t[:, ::1] ends,
                       const int64_t[::1] member_module, double radius, double within)
# distance of segments a0-a1 and b0-b1 (3,) each; st (2,) gets (s, t), u (3,) the unit vector
# from the closest point on b to that on a
cdef double _segments(const double* a0, const double* a1, const double* b0, const double* b1,
                      double* st, double* u) noexcept nogil
