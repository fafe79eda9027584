# The passes of chain_point.pyx that other kernels (sqp_terms, polish, lifted) call: one
# definition each (cpdef: the same functions Python calls). They take the GIL and build the
# tuples of chain_point.pyx's docstring (values, rates, model), with fresh arrays.

# the values tuple of a solved pose (x (3n,), theta, nodes (n, 3), rots, parent (n, 3, 3),
# points (J, 3) are put in the tuple as they are)
cpdef tuple pose_values(object x, object theta, object nodes, object rots, object parent,
                        object points, tuple model, double within, double rho)
# (ok, residual, values): forward kinematics from theta0 (n, 3) (or symmetric), then pose_values
cpdef tuple point_values(object x, const double[:, ::1] theta0, bint symmetric, tuple model,
                         double within, double rho)
# the rates tuple of a point
cpdef tuple point_rates(tuple values, tuple model)
# the tip Jacobian (3, 3n) of a point
cpdef object tip_jacobian(tuple values, tuple model)
# (x_ref, d2top, domega, d2g, d2h): views of a second-derivative cache (SECOND_SIZE * n,)
cpdef tuple second_views(object cache, Py_ssize_t n)
# the cache (SECOND_SIZE * n,) of the exact second derivatives at x (3n,), theta (n, 3)
cdef object _packed_second(const double[::1] p, const double[::1] x, const double[:, ::1] theta)
