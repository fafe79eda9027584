# The cdef core of kinematics.pyx that other kernels (paper.pyx) call: one definition each.

cdef int _inverse_cs(const double* p, const double* top, double* cs) noexcept nogil
cdef void _lengths_from_cs(const double* p, const double* cs, double* lengths) noexcept nogil
cdef void _frame_step(const double* prev, const double* base, const double* node,
                      double* top, double* rot) noexcept nogil
cdef int _check_p(const double[::1] p) except -1
