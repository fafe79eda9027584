# The cdef core of self_clearance.pyx that other kernels (detour.pyx) call: one definition.
from libc.stdint cimport int64_t

# the least surface distance of the self pairs of members ends (m, 2) (rows into points (J, 3))
# of modules member_module (m,) (inputs as self_minimum checks them; not checked here) if it is
# below limit, else limit (limit = +inf: always the least); its members into best[0] < best[1]
# (-1, -1 without such pairs); MemoryError if scratch fails
cdef double _self_minimum(const double[:, ::1] points, const int64_t[:, ::1] ends,
                          const int64_t[::1] member_module, double radius, double limit,
                          Py_ssize_t* best) except? -2.0
