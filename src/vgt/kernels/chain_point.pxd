# The cdef core of chain_point.pyx that other kernels (sqp_terms, polish, lifted) call: one
# definition each. They take the GIL and build the tuples of chain_point.pyx's docstring (values,
# rates, model), with fresh arrays, exactly as the defs of the same names without "_" return them.

# the values tuple of a solved pose (x (3n,), theta, nodes (n, 3), rots, parent (n, 3, 3),
# points (J, 3) are put in the tuple as they are)
cdef tuple _pose_values(object x, object theta, object nodes, object rots, object parent,
                        object points, tuple model, double within, double rho)
# (ok, residual, values): forward kinematics from theta0 (n, 3) (or symmetric), then _pose_values
cdef tuple _point_values(object x, const double[:, ::1] theta0, bint symmetric, tuple model,
                         double within, double rho)
# the rates tuple of a point
cdef tuple _point_rates(tuple values, tuple model)
# the tip Jacobian (3, 3n) of a point
cdef object _tip_jacobian(tuple values, tuple model)
# (x_ref, d2top, domega, d2g, d2h): views of a second-derivative cache (SECOND_SIZE * n,)
cdef tuple _second_views(object cache, Py_ssize_t n)
# the cache (SECOND_SIZE * n,) of the exact second derivatives at x (3n,), theta (n, 3)
cdef object _packed_second(const double[::1] p, const double[::1] x, const double[:, ::1] theta)
