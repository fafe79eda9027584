# The cdef core of kinematics.pyx that other kernels (paper.pyx, check.pyx) call: one definition each.

cdef int _inverse_cs(const double* p, const double* top, double* cs) noexcept nogil
cdef void _lengths_from_cs(const double* p, const double* cs, double* lengths) noexcept nogil
cdef void _frame_step(const double* prev, const double* base, const double* node,
                      double* top, double* rot) noexcept nogil
cdef int _check_p(const double[::1] p) except -1
cdef Py_ssize_t _chain_fk_one(const double* p, const double* act, const double* initial,
                              bint symmetric, Py_ssize_t n, double* theta, double* nodes,
                              double* rots, double* residual, unsigned char* status) noexcept nogil
cdef void _chain_joints_one(const double* p, const double* theta, const double* nodes,
                            const double* rots, Py_ssize_t n, double* points,
                            double* parent) noexcept nogil
