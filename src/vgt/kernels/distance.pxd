# The cdef core of distance.pyx that other kernels (check.pyx) call: one definition each.
from libc.stdint cimport int64_t

cdef void _pair_clearances(const double[:, ::1] points, const int64_t[:, ::1] ends,
                           const int64_t[::1] kinds, const double[:, ::1] params, double radius,
                           double[:, ::1] clear) noexcept nogil
cdef (double, Py_ssize_t) _minima(const double[:, ::1] clear, double[::1] per_member,
                                  double[::1] per_obstacle) noexcept nogil
cdef int _check_packed(const int64_t[::1] kinds, const double[:, ::1] params) except -1
# ValueError naming the argument unless got == want (rows, or any count)
cdef int _check_rows(str name, Py_ssize_t got, Py_ssize_t want) except -1
# one segment (a, b) or point p (3,) to one obstacle (par its parameter row): the signed
# distance; g (3,) the point gradient at the minimiser t (segment); NaN for an unknown kind
cdef double _segment(int64_t kind, const double* par, const double* a, const double* b,
                     double* g, double* t) noexcept nogil
cdef double _point(int64_t kind, const double* par, const double* p, double* g) noexcept nogil
