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

# One configuration of n modules, for the planner's kernels (chain_point, sqp_terms, lifted).
# Row-major blocks: act, theta0, theta, nodes (n, 3); rots, parent (n, 3, 3); points (9 n + 3, 3);
# dtop, omega (n, 3, 3) (coord, k); dg, dh (n, 3, 3, 3) (node, coord, k);
# d2top, domega (n, 3, 3, 3) (a, coord, b); d2g, d2h (n, 3, 3, 3, 3) (a, node, coord, b).
# Each returns False on failure: _chain_state_core if a module cannot be assembled or Newton
# from its start misses the assembly branch (no continuation; outputs NaN), the derivative
# cores if a module is degenerate (that module's outputs NaN, the others written).
cdef bint _chain_state_core(const double* p, const double* act, const double* theta0,
                            bint symmetric, Py_ssize_t n, double* theta, double* nodes,
                            double* rots, double* parent, double* points,
                            double* residual) noexcept nogil
cdef bint _chain_derivatives_core(const double* p, const double* act, const double* theta,
                                  Py_ssize_t n, double* dtop, double* omega, double* dg,
                                  double* dh) noexcept nogil
cdef bint _chain_second_core(const double* p, const double* act, const double* theta,
                             Py_ssize_t n, double* d2top, double* domega, double* d2g,
                             double* d2h) noexcept nogil
