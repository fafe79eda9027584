# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""Kinematics of one module and of a chain, compiled ahead of use: the one source.

Imports nothing from ``vgt`` (the bottom layer, below the core).

Pure functions on float64 arrays and the packed geometry vector ``p``
(``PARAM_SIZE`` floats at the offsets ``P_*``; built by
:class:`vgt.geometry.ModuleGeometry` as ``geom.packed``). Every batch function
loops over its leading axis ``b`` here, in C, and writes into arrays the
caller allocated (C-contiguous float64; status arrays uint8 or int64). No
function raises for a bad configuration: each returns a status (per row, and
the index of the first bad row or -1); only mismatched array shapes raise
``ValueError``. Conventions: ``docs/conventions.md``.

Formulas (``c = cos theta``, ``s = sin theta``; actuator ``k`` joins
``G_k`` and ``G_{k+1}``, indices mod 3):

- closure ``F_k = 4N^2 c_k c_{k+1} - 8N^2 s_k s_{k+1} - 12 N r (c_k + c_{k+1})
  + (8 l^2 - l0^2 - 4 l_k^2)``, cyclic bidiagonal ``dF/dtheta``;
- middle nodes ``G_m = M_m + N (c_m e_m + s_m n0)``, middle plane
  ``U = w / |w|``, ``w = (G_2 - G_1) x (G_3 - G_1)``, ``d = G_1 . U``;
- top ``Ot = (2d + s) U``, ``Q = (I - 2 U U^T) diag(-1, 1, 1)``;
- inverse: ``A_m cos + B sin = C_m`` with ``A_m = N U.e_m``, ``B = N U.n0``,
  ``C_m = (|Ot| - s)/2 + (r/N) A_m``, the root with the larger angle in
  ``(0, pi)``; ``l_k^2 = l0^2/4 + 2N^2 + N^2 (c_k c_j - 2 s_k s_j) - 3 N r (c_k + c_j)``;
- derivatives: ``dtheta/dl = (dF/dtheta)^{-1} diag(8 l)``,
  ``dG_m = N (-s_m e_m + c_m n0) dtheta_m``, ``dU = (I - U U^T) dw / |w|``,
  ``dOt = 2 (dG_1.U + G_1.dU) U + (2d + s) dU``, ``omega = 2 U x dU``,
  ``dH_m = dG_m + s dU``.
"""

from libc.math cimport NAN, acos, atan2, cos, fabs, isfinite, sin, sqrt
from libc.stdint cimport int64_t

cdef enum:
    I_N = 0
    I_R = 1
    I_BATTEN = 2
    I_LONGERON = 3
    I_OFFSET = 4
    I_MID = 5
    I_INWARD = 14
    I_VERT = 23
    I_SIZE = 32

# the layout of ``p``, for Python ((3, 3) blocks row-major, row = side i)
P_N = I_N  #: ``N = sqrt(l^2 - l0^2 / 4)``, radius of the middle nodes' circles
P_R = I_R  #: ``r = l0 / (2 sqrt 3)``, inradius of the batten triangle
P_BATTEN = I_BATTEN  #: ``l0``
P_LONGERON = I_LONGERON  #: ``l``
P_OFFSET = I_OFFSET  #: ``s``, the joint offset
P_MID = I_MID  #: midpoints ``M_i`` (3, 3)
P_INWARD = I_INWARD  #: inward side directions ``e_i`` (3, 3)
P_VERT = I_VERT  #: vertices ``V_a`` (3, 3)
PARAM_SIZE = I_SIZE

cdef double _REL_TOL = 1e-12
REL_TOL = _REL_TOL  #: relative actuator-length residual the forward solvers reach
cdef double PI = 3.141592653589793
cdef double HALF_PI = 0.5 * 3.141592653589793
cdef double SYM_FALLBACK = acos(-1.0 / 3.0)

# row status of forward
FORWARD_OK = 0
FORWARD_NOT_POSITIVE = 1  #: an actuator length is <= 0
FORWARD_TRIANGLE = 2  #: the lengths break the strict triangle inequality
FORWARD_NO_BRANCH = 3  #: no solution on the assembly branch was found
# row status of inverse: 0 reachable, 1 behind the base, 2 + i side i has no root


# ---------------------------------------------------------------- checks of the arguments
cdef int _check(str name, Py_ssize_t got, Py_ssize_t want) except -1:
    if got != want:
        raise ValueError(f"{name}: expected {want} rows, got {got}")
    return 0


cdef int _check_p(const double[::1] p) except -1:
    if p.shape[0] != I_SIZE:
        raise ValueError(f"p: expected {I_SIZE} values, got {p.shape[0]}")
    return 0


# ---------------------------------------------------------------- closure equations
cdef inline double _max3(double a, double b, double c) noexcept nogil:
    if a != a or b != b or c != c:
        return NAN
    cdef double m = c if c > b else b
    return m if m > a else a


cdef inline double _closure(const double* p, double c, double s, double cj, double sj,
                            double length) noexcept nogil:
    cdef double n = p[I_N], r = p[I_R], l0 = p[I_BATTEN], l = p[I_LONGERON]
    return (4 * n * n * (c * cj - 2 * s * sj) - 12 * n * r * (c + cj)
            + (8 * l * l - l0 * l0 - 4 * length * length))


cdef inline void _closure_partials(const double* p, double c, double s, double cj, double sj,
                                   double* d_i, double* d_j) noexcept nogil:
    cdef double n = p[I_N], r = p[I_R]
    d_i[0] = -4 * n * n * s * cj - 8 * n * n * c * sj + 12 * n * r * s
    d_j[0] = -4 * n * n * c * sj - 8 * n * n * s * cj + 12 * n * r * sj


cdef inline bint _cyclic_solve(double a0, double a1, double a2, double b0, double b1, double b2,
                               double r0, double r1, double r2, double* x) noexcept nogil:
    """``a_k x_k + b_k x_{k+1} = r_k`` (k mod 3) by Cramer's rule; False if singular."""
    cdef double det = a0 * a1 * a2 + b0 * b1 * b2
    if det == 0.0:
        x[0] = NAN; x[1] = NAN; x[2] = NAN
        return False
    cdef double x0 = r0 * a1 * a2 - b0 * r1 * a2 + b0 * b1 * r2
    cdef double x1 = r1 * a2 * a0 - b1 * r2 * a0 + b1 * b2 * r0
    cdef double x2 = r2 * a0 * a1 - b2 * r0 * a1 + b2 * b0 * r1
    x[0] = x0 / det; x[1] = x1 / det; x[2] = x2 / det
    return True


cdef inline double _closure_norm(const double* p, double t0, double t1, double t2,
                                 const double* lengths) noexcept nogil:
    """``max_k |F_k| / (4 l_k^2)``."""
    cdef double c0 = cos(t0), c1 = cos(t1), c2 = cos(t2)
    cdef double s0 = sin(t0), s1 = sin(t1), s2 = sin(t2)
    cdef double l0 = lengths[0], l1 = lengths[1], l2 = lengths[2]
    cdef double f0 = _closure(p, c0, s0, c1, s1, l0)
    cdef double f1 = _closure(p, c1, s1, c2, s2, l1)
    cdef double f2 = _closure(p, c2, s2, c0, s0, l2)
    return _max3(fabs(f0) / (4.0 * l0 * l0), fabs(f1) / (4.0 * l1 * l1),
                 fabs(f2) / (4.0 * l2 * l2))


cdef inline bint _newton_step(const double* p, double t0, double t1, double t2,
                              const double* lengths, double* x) noexcept nogil:
    cdef double c0 = cos(t0), c1 = cos(t1), c2 = cos(t2)
    cdef double s0 = sin(t0), s1 = sin(t1), s2 = sin(t2)
    cdef double a0, b0, a1, b1, a2, b2
    _closure_partials(p, c0, s0, c1, s1, &a0, &b0)
    _closure_partials(p, c1, s1, c2, s2, &a1, &b1)
    _closure_partials(p, c2, s2, c0, s0, &a2, &b2)
    cdef double f0 = _closure(p, c0, s0, c1, s1, lengths[0])
    cdef double f1 = _closure(p, c1, s1, c2, s2, lengths[1])
    cdef double f2 = _closure(p, c2, s2, c0, s0, lengths[2])
    return _cyclic_solve(a0, a1, a2, b0, b1, b2, -f0, -f1, -f2, x)


# ---------------------------------------------------------------- forward kinematics
cdef bint _newton(const double* p, const double* lengths, double* theta, int iters) noexcept nogil:
    """Newton from ``theta`` (3,), in place, with backtracking: True if converged.

    At most ``iters`` steps, each halved up to 11 times until the residual
    norm drops; stops at ``REL_TOL / 4``, succeeds at ``4 REL_TOL``. A singular
    step fails at once (theta NaN).
    """
    cdef double t0 = theta[0], t1 = theta[1], t2 = theta[2]
    cdef double norm = _closure_norm(p, t0, t1, t2, lengths)
    cdef double x[3]
    cdef double alpha, n0 = t0, n1 = t1, n2 = t2, trial = norm
    cdef int it, h
    for it in range(iters):
        if norm <= 0.25 * _REL_TOL:
            break
        if not _newton_step(p, t0, t1, t2, lengths, x):
            theta[0] = NAN; theta[1] = NAN; theta[2] = NAN
            return False
        alpha = 1.0
        for h in range(12):
            n0 = t0 + alpha * x[0]; n1 = t1 + alpha * x[1]; n2 = t2 + alpha * x[2]
            trial = _closure_norm(p, n0, n1, n2, lengths)
            if (trial < norm) or not (norm > 1e-14):
                break
            alpha = 0.5 * alpha
        t0 = n0; t1 = n1; t2 = n2; norm = trial
    theta[0] = t0; theta[1] = t1; theta[2] = t2
    return isfinite(norm) and norm <= 4 * _REL_TOL


cdef inline bint _on_branch(const double* theta, double lo) noexcept nogil:
    return (lo < theta[0] < PI) and (lo < theta[1] < PI) and (lo < theta[2] < PI)


cdef inline int _assembly_status(const double* lengths) noexcept nogil:
    cdef double total = lengths[0] + lengths[1] + lengths[2]
    cdef int k
    for k in range(3):
        if not lengths[k] > 0:
            return 1
    for k in range(3):
        if 2 * lengths[k] >= total:
            return 2
    return 0


cdef inline double _symmetric_angle(const double* p, double length) noexcept nogil:
    """Face angle of the symmetric module with every actuator ``length``; NaN if none."""
    cdef double n = p[I_N], r = p[I_R], l0 = p[I_BATTEN], l = p[I_LONGERON]
    cdef double k = 8 * l * l - l0 * l0 - 4 * length * length
    cdef double disc = r * r - (k - 8 * n * n) / 12.0
    if not disc >= 0:
        return NAN
    cdef double c = (r - sqrt(disc)) / n
    if not -1.0 <= c <= 1.0:
        return NAN
    return acos(c)


cdef inline void _start_angles(const double* p, const double* lengths, const double* theta0,
                               bint symmetric, double* theta) noexcept nogil:
    """``theta0``, or the symmetric module of the mean length; non-finite -> arccos(-1/3)."""
    cdef double t
    cdef int k
    if symmetric:
        t = _symmetric_angle(p, (lengths[0] + lengths[1] + lengths[2]) / 3)
        if not isfinite(t):
            t = SYM_FALLBACK
        theta[0] = t; theta[1] = t; theta[2] = t
        return
    for k in range(3):
        theta[k] = theta0[k] if isfinite(theta0[k]) else SYM_FALLBACK


cdef bint _continuation(const double* p, const double* lengths, double* theta) noexcept nogil:
    """Follow the assembly branch from the straight module along the line in actuator space.

    From all actuators ``l0`` to ``lengths`` in 16 equal steps, Newton (30
    steps) at each, every angle kept in ``(0, pi)``.
    """
    cdef double base = p[I_BATTEN]
    cdef double target[3]
    cdef double t = _symmetric_angle(p, base)
    cdef int step, k
    theta[0] = t; theta[1] = t; theta[2] = t
    for step in range(1, 17):
        t = step / 16.0
        for k in range(3):
            target[k] = base + t * (lengths[k] - base)
        if not (_newton(p, target, theta, 30) and _on_branch(theta, 0.0)):
            return False
    return True


cdef int _forward_angles(const double* p, const double* lengths, const double* theta0,
                         bint symmetric, bint continuation, double* theta) noexcept nogil:
    """Assembly-branch face angles into ``theta``; a ``FORWARD_*`` status (NaN unless 0).

    Without ``continuation`` only Newton from the start is tried (status 3 if it misses).
    """
    cdef int status = _assembly_status(lengths)
    if status == 0:
        _start_angles(p, lengths, theta0, symmetric, theta)
        # within the stroke every face angle exceeds 90 deg; far outside it the
        # branch may cross 90 deg, so an answer off that range is re-derived by
        # continuation, which follows the branch itself
        if _newton(p, lengths, theta, 40) and _on_branch(theta, HALF_PI):
            return 0
        if continuation and _continuation(p, lengths, theta):
            return 0
        status = 3
    theta[0] = NAN; theta[1] = NAN; theta[2] = NAN
    return status


# ---------------------------------------------------------------- pose from face angles
cdef inline void _trig(const double* theta, double* cs) noexcept nogil:
    cdef int m
    for m in range(3):
        cs[m] = cos(theta[m]); cs[3 + m] = sin(theta[m])


cdef inline void _middle_nodes(const double* p, const double* cs, double* g) noexcept nogil:
    cdef double nn = p[I_N], c, s, n0
    cdef int m, q
    for m in range(3):
        c = cs[m]; s = cs[3 + m]
        for q in range(3):
            n0 = 1.0 if q == 0 else 0.0
            g[3 * m + q] = p[I_MID + 3 * m + q] + nn * (c * p[I_INWARD + 3 * m + q] + s * n0)


cdef inline double _middle_plane(const double* g, double* u, double* d) noexcept nogil:
    """Unit normal ``U`` and ``d = G_1 . U`` of the plane through ``g``; returns ``|w|``."""
    cdef double ax = g[3] - g[0], ay = g[4] - g[1], az = g[5] - g[2]
    cdef double bx = g[6] - g[0], by = g[7] - g[1], bz = g[8] - g[2]
    cdef double wx = ay * bz - az * by, wy = az * bx - ax * bz, wz = ax * by - ay * bx
    cdef double wn = sqrt(wx * wx + wy * wy + wz * wz)
    if not wn > 0:
        u[0] = NAN; u[1] = NAN; u[2] = NAN; d[0] = NAN
        return wn
    u[0] = wx / wn; u[1] = wy / wn; u[2] = wz / wn
    d[0] = g[0] * u[0] + g[1] * u[1] + g[2] * u[2]
    return wn


cdef inline double _length_residual(const double* g, const double* lengths) noexcept nogil:
    """Largest ``| |G_{k+1} - G_k| - l_k | / l_k``."""
    cdef double worst = 0.0, dx, dy, dz, err
    cdef int k, j
    for k in range(3):
        j = (k + 1) % 3
        dx = g[3 * j] - g[3 * k]; dy = g[3 * j + 1] - g[3 * k + 1]; dz = g[3 * j + 2] - g[3 * k + 2]
        err = fabs(sqrt(dx * dx + dy * dy + dz * dz) - lengths[k]) / lengths[k]
        worst = _max3(worst, err, err)
    return worst


cdef inline void _top_frame(const double* p, const double* u, double d, double* top,
                            double* rot) noexcept nogil:
    """``Ot = (2d + s) U`` and ``Q = (I - 2 U U^T) diag(-1, 1, 1)`` (row-major)."""
    cdef double lift = 2.0 * d + p[I_OFFSET], h
    cdef int a, b
    for a in range(3):
        top[a] = lift * u[a]
        for b in range(3):
            h = (1.0 if a == b else 0.0) - 2.0 * u[a] * u[b]
            rot[3 * a + b] = -h if b == 0 else h


cdef bint _pose(const double* p, const double* theta, double* top, double* rot, double* g,
                double* u) noexcept nogil:
    """Pose of the top from face angles; False (NaN frame) if the middle plane is degenerate."""
    cdef double cs[6]
    cdef double d
    _trig(theta, cs)
    _middle_nodes(p, cs, g)
    cdef double wn = _middle_plane(g, u, &d)
    _top_frame(p, u, d, top, rot)
    return wn > 0


# ---------------------------------------------------------------- inverse kinematics
cdef int _inverse_cs(const double* p, const double* top, double* cs) noexcept nogil:
    """Cosines ``cs[0:3]`` and sines ``cs[3:6]`` of the assembly branch, and a reachability code.

    Code 0 reachable; 1 behind the base (``U . n0 <= 0``); ``2 + i`` side ``i``
    has no real root in ``(0, pi)``.
    """
    cdef double x = top[0], y = top[1], z = top[2]
    cdef double rho = sqrt(x * x + y * y + z * z)
    cdef double n = p[I_N], r = p[I_R]
    cdef double ux, uy, uz, a, b, c, r2, w, cp, sp, cm, sm, half_d
    cdef int i
    if not rho > 0:
        return 1
    ux = x / rho; uy = y / rho; uz = z / rho
    if not ux > 0:
        return 1
    half_d = 0.5 * (rho - p[I_OFFSET])
    b = n * ux
    for i in range(3):
        a = n * (ux * p[I_INWARD + 3 * i] + uy * p[I_INWARD + 3 * i + 1]
                 + uz * p[I_INWARD + 3 * i + 2])
        c = half_d + (r / n) * a
        r2 = a * a + b * b
        w = sqrt(r2 - c * c)  # NaN: no real root, and both tests below fail
        cp = (a * c - b * w) / r2; sp = (b * c + a * w) / r2
        cm = (a * c + b * w) / r2; sm = (b * c - a * w) / r2
        if sp > 0 and not (sm > 0 and cm < cp):
            cs[i] = cp; cs[3 + i] = sp
        elif sm > 0:
            cs[i] = cm; cs[3 + i] = sm
        else:
            return 2 + i
    return 0


cdef void _lengths_from_cs(const double* p, const double* cs, double* lengths) noexcept nogil:
    cdef double n = p[I_N], r = p[I_R], l0 = p[I_BATTEN]
    cdef double n2 = n * n, ci, cj, si, sj
    cdef int i, j
    for i in range(3):
        j = (i + 1) % 3
        ci = cs[i]; cj = cs[j]; si = cs[3 + i]; sj = cs[3 + j]
        lengths[i] = sqrt(l0 * l0 / 4 + 2 * n2 + n2 * (ci * cj - 2 * si * sj)
                          - 3 * n * r * (ci + cj))


# ---------------------------------------------------------------- pose derivatives
cdef inline void _cross3(const double* x, const double* y, double* o) noexcept nogil:
    o[0] = x[1] * y[2] - x[2] * y[1]
    o[1] = x[2] * y[0] - x[0] * y[2]
    o[2] = x[0] * y[1] - x[1] * y[0]


cdef struct ModuleFirst:
    # one module's first-order intermediates, kept for its second derivatives
    double cs[6]  # cos theta_m, then sin theta_m
    double g[9]  # middle nodes G (node, coord)
    double u[3]  # middle-plane normal U
    double dd[3]  # d(G_1 . U) / dl_k
    double dth[9]  # dtheta_m / dl_k (m, k)
    double dw[9]  # dw / dl_k (coord, k)
    double du[9]  # dU / dl_k (coord, k)
    double part[6]  # dF_k/dtheta_k (k), then dF_k/dtheta_{k+1} (3 + k)
    double wn  # |w|
    double d  # G_1 . U


cdef bint _module_first(const double* p, const double* lengths, const double* theta,
                        ModuleFirst* w, double* dtop, double* omega, double* dg,
                        double* dh) noexcept nogil:
    """First derivatives of one module's pose w.r.t. its actuators (last index: actuator k).

    ``dtop``, ``omega`` (coord, k), ``dg``, ``dh`` (node, coord, k); the
    intermediates into ``w``. False if the closure Jacobian or the middle
    plane is degenerate (outputs partial).
    """
    cdef double s = p[I_OFFSET]
    cdef double* cs = w.cs
    cdef double* g = w.g
    cdef double* u = w.u
    cdef double* dth = w.dth
    cdef double* dw = w.dw
    cdef double* du = w.du
    cdef double* part = w.part
    cdef double x[3]
    cdef double y[3]
    cdef double r1[3]
    cdef double r2[3]
    cdef double e21[3]
    cdef double e31[3]
    cdef double duk[3]
    cdef double om[3]
    cdef double d, wn, rhs, nn, n0, tangent, along, acc
    cdef int k, j, m, q, c
    _trig(theta, cs)
    _middle_nodes(p, cs, g)
    wn = _middle_plane(g, u, &d)
    w.wn = wn; w.d = d
    for k in range(3):
        j = (k + 1) % 3
        _closure_partials(p, cs[k], cs[3 + k], cs[j], cs[3 + j], &part[k], &part[3 + k])
    if not wn > 0:
        return False
    for k in range(3):  # dF/dtheta . dtheta/dl_k = -dF/dl_k = 8 l_k e_k
        rhs = 8.0 * lengths[k]
        if not _cyclic_solve(part[0], part[1], part[2], part[3], part[4], part[5],
                             rhs if k == 0 else 0.0, rhs if k == 1 else 0.0,
                             rhs if k == 2 else 0.0, x):
            return False
        dth[k] = x[0]; dth[3 + k] = x[1]; dth[6 + k] = x[2]
    nn = p[I_N]
    for m in range(3):
        for q in range(3):
            n0 = 1.0 if q == 0 else 0.0
            tangent = nn * (-cs[3 + m] * p[I_INWARD + 3 * m + q] + cs[m] * n0)
            for k in range(3):
                dg[9 * m + 3 * q + k] = tangent * dth[3 * m + k]
    for c in range(3):
        e21[c] = g[3 + c] - g[c]; e31[c] = g[6 + c] - g[c]
    for k in range(3):
        for c in range(3):
            r1[c] = dg[9 + 3 * c + k] - dg[3 * c + k]
            r2[c] = dg[18 + 3 * c + k] - dg[3 * c + k]
        _cross3(r1, e31, x)
        _cross3(e21, r2, y)
        for c in range(3):
            dw[3 * c + k] = x[c] + y[c]
        along = u[0] * dw[k] + u[1] * dw[3 + k] + u[2] * dw[6 + k]
        for c in range(3):
            du[3 * c + k] = (dw[3 * c + k] - u[c] * along) / wn
    for k in range(3):
        acc = 0.0  # dd = dG_1 . U + G_1 . dU
        for c in range(3):
            acc += dg[3 * c + k] * u[c]
        for c in range(3):
            acc += g[c] * du[3 * c + k]
        w.dd[k] = acc
        for c in range(3):
            dtop[3 * c + k] = 2.0 * u[c] * acc + (2.0 * d + s) * du[3 * c + k]
        duk[0] = du[k]; duk[1] = du[3 + k]; duk[2] = du[6 + k]
        _cross3(u, duk, om)
        for c in range(3):
            omega[3 * c + k] = 2.0 * om[c]
            for m in range(3):
                dh[9 * m + 3 * c + k] = dg[9 * m + 3 * c + k] + s * du[3 * c + k]
    return True


cdef bint _module_derivatives(const double* p, const double* lengths, const double* theta,
                              double* dth, double* du, double* dtop, double* omega, double* dg,
                              double* dh) noexcept nogil:
    """:func:`_module_first` with ``dtheta_m/dl_k`` (m, k) and ``dU/dl_k`` (coord, k) out."""
    cdef ModuleFirst w
    cdef bint ok = _module_first(p, lengths, theta, &w, dtop, omega, dg, dh)
    cdef int k
    if ok:
        for k in range(9):
            dth[k] = w.dth[k]; du[k] = w.du[k]
    return ok


# ---------------------------------------------------------------- pose second derivatives
cdef inline void _closure_curvature(const double* p, double c, double s, double cj, double sj,
                                    double* kk, double* kj, double* jj) noexcept nogil:
    """Second partials ``F_k,kk``, ``F_k,kj``, ``F_k,jj`` of closure ``k`` (``j = k + 1``)."""
    cdef double n = p[I_N], r = p[I_R]
    cdef double a = 4 * n * n, b = -8 * n * n, e = -12 * n * r
    cdef double cross = -a * c * cj - b * s * sj
    kk[0] = cross - e * c
    kj[0] = a * s * sj + b * c * cj
    jj[0] = cross - e * cj


cdef inline double _curvature_rhs(const ModuleFirst* w, const double* curv, int k, int a,
                                  int b) noexcept nogil:
    """``-F_k,thth[theta_a, theta_b] + 8 delta_ka delta_kb`` (``curv``: row r, equation k)."""
    cdef int j = (k + 1) % 3
    cdef double tka = w.dth[3 * k + a], tkb = w.dth[3 * k + b]
    cdef double tja = w.dth[3 * j + a], tjb = w.dth[3 * j + b]
    cdef double quad = (curv[k] * tka * tkb + curv[3 + k] * (tka * tjb + tja * tkb)
                        + curv[6 + k] * tja * tjb)
    return -quad + (8.0 if (k == a and k == b) else 0.0)


cdef inline void _edge(const double* arr, int node, int stride, int offset,
                       double* out) noexcept nogil:
    """``arr[node] - arr[0]`` of a (node, coord) block with the given strides, as (3,)."""
    cdef int c
    for c in range(3):
        out[c] = arr[node * 3 * stride + c * stride + offset] - arr[c * stride + offset]


cdef bint _module_second(const double* p, const double* lengths, const double* theta,
                         double* d2top, double* domega, double* d2g,
                         double* d2h) noexcept nogil:
    """Exact second derivatives of one module's pose w.r.t. its actuators (local frame).

    ``d2top``, ``domega`` (a, coord, b): ``d^2 Ot / dl_a dl_b`` and
    ``d omega_b / dl_a``; ``d2g``, ``d2h`` (a, node, coord, b). Differentiates
    :func:`_module_first` once more (:func:`second` lists the formulas).
    False if the module is degenerate (outputs partial).
    """
    cdef ModuleFirst w
    cdef double first[18]
    cdef double dg[27]
    cdef double dh[27]
    cdef double curv[9]
    cdef double th[3]
    cdef double d2u[3]
    cdef double d2w[3]
    cdef double e21[3]
    cdef double e31[3]
    cdef double x1[3]
    cdef double x2[3]
    cdef double t[3]
    cdef double dua[3]
    cdef double dub[3]
    cdef double spin[3]
    cdef double tilt[3]
    cdef double s = p[I_OFFSET], nn = p[I_N], wn, d, d2d, along_a, along_b, mixed
    cdef double c_, s_, rate, n0, e, bend, tangent
    cdef int a, b, k, j, m, q, c
    if not _module_first(p, lengths, theta, &w, first, &first[9], dg, dh):
        return False
    wn = w.wn; d = w.d
    for k in range(3):
        j = (k + 1) % 3
        _closure_curvature(p, w.cs[k], w.cs[3 + k], w.cs[j], w.cs[3 + j], &curv[k],
                           &curv[3 + k], &curv[6 + k])
    for c in range(3):
        e21[c] = w.g[3 + c] - w.g[c]; e31[c] = w.g[6 + c] - w.g[c]
    for a in range(3):
        for b in range(a, 3):  # symmetric in (a, b) but for the spin term of omega
            # J theta_ab = rhs
            if not _cyclic_solve(w.part[0], w.part[1], w.part[2], w.part[3], w.part[4],
                                 w.part[5], _curvature_rhs(&w, curv, 0, a, b),
                                 _curvature_rhs(&w, curv, 1, a, b),
                                 _curvature_rhs(&w, curv, 2, a, b), th):
                return False
            for m in range(3):  # d^2 G_m
                c_ = w.cs[m]; s_ = w.cs[3 + m]
                rate = w.dth[3 * m + a] * w.dth[3 * m + b]
                for q in range(3):
                    n0 = 1.0 if q == 0 else 0.0
                    e = p[I_INWARD + 3 * m + q]
                    bend = nn * (-c_ * e - s_ * n0)
                    tangent = nn * (-s_ * e + c_ * n0)
                    d2g[27 * a + 9 * m + 3 * q + b] = bend * rate + tangent * th[m]
            # d^2 w = e21_ab x e31 + e21_b x e31_a + e21_a x e31_b + e21 x e31_ab
            _edge(&d2g[27 * a], 1, 3, b, x1)
            _cross3(x1, e31, d2w)
            _edge(dg, 1, 3, b, x1); _edge(dg, 2, 3, a, x2)
            _cross3(x1, x2, t)
            for c in range(3):
                d2w[c] = d2w[c] + t[c]
            _edge(dg, 1, 3, a, x1); _edge(dg, 2, 3, b, x2)
            _cross3(x1, x2, t)
            for c in range(3):
                d2w[c] = d2w[c] + t[c]
            _edge(&d2g[27 * a], 2, 3, b, x2)
            _cross3(e21, x2, t)
            for c in range(3):
                d2w[c] = d2w[c] + t[c]
            # d^2 U
            along_a = w.dw[a] * w.u[0] + w.dw[3 + a] * w.u[1] + w.dw[6 + a] * w.u[2]
            along_b = w.dw[b] * w.u[0] + w.dw[3 + b] * w.u[1] + w.dw[6 + b] * w.u[2]
            for c in range(3):
                dua[c] = w.du[3 * c + a]; dub[c] = w.du[3 * c + b]
            mixed = w.dw[b] * dua[0] + w.dw[3 + b] * dua[1] + w.dw[6 + b] * dua[2]
            mixed = mixed + w.u[0] * d2w[0]
            mixed = mixed + w.u[1] * d2w[1]
            mixed = mixed + w.u[2] * d2w[2]
            for c in range(3):
                d2u[c] = (d2w[c] - dua[c] * along_b - dub[c] * along_a - w.u[c] * mixed) / wn
            d2d = 0.0  # d^2 (G_1 . U)
            for c in range(3):
                d2d += d2g[27 * a + 3 * c + b] * w.u[c] + dg[3 * c + b] * dua[c]
                d2d += dg[3 * c + a] * dub[c] + w.g[c] * d2u[c]
            _cross3(dua, dub, spin)
            _cross3(w.u, d2u, tilt)
            for c in range(3):
                d2top[9 * a + 3 * c + b] = (2.0 * d2d * w.u[c] + 2.0 * w.dd[b] * dua[c]
                                            + 2.0 * w.dd[a] * dub[c] + (2.0 * d + s) * d2u[c])
                d2top[9 * b + 3 * c + a] = d2top[9 * a + 3 * c + b]
                domega[9 * a + 3 * c + b] = 2.0 * spin[c] + 2.0 * tilt[c]
                domega[9 * b + 3 * c + a] = -2.0 * spin[c] + 2.0 * tilt[c]
                for m in range(3):
                    d2g[27 * b + 9 * m + 3 * c + a] = d2g[27 * a + 9 * m + 3 * c + b]
                    d2h[27 * a + 9 * m + 3 * c + b] = d2g[27 * a + 9 * m + 3 * c + b] + s * d2u[c]
                    d2h[27 * b + 9 * m + 3 * c + a] = d2h[27 * a + 9 * m + 3 * c + b]
    return True


cdef inline void _fill_nan(double* x, int count) noexcept nogil:
    cdef int k
    for k in range(count):
        x[k] = NAN


# ---------------------------------------------------------------- one module, batched
def newton(const double[::1] p, const double[:, ::1] lengths, double[:, ::1] theta, int iters,
           unsigned char[::1] ok):
    """Newton on the closure equations from ``theta``, in place, for every row (any mode).

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    lengths : array, shape (b, 3)
        Actuator lengths.
    theta : array, shape (b, 3)
        Start face angles (rad); overwritten by the last iterate.
    iters : int
        Most Newton steps.
    ok : array of uint8, shape (b,)
        Output: 1 where the relative residual reached ``4 REL_TOL``.

    Returns
    -------
    int
        How many rows converged.
    """
    cdef Py_ssize_t b = lengths.shape[0], i
    cdef int count = 0
    _check_p(p); _check("theta", theta.shape[0], b); _check("ok", ok.shape[0], b)
    with nogil:
        for i in range(b):
            ok[i] = _newton(&p[0], &lengths[i, 0], &theta[i, 0], iters)
            count += ok[i]
    return count


def forward(const double[::1] p, const double[:, ::1] lengths, const double[:, ::1] initial,
            bint symmetric, double[:, ::1] theta, double[:, ::1] top, double[:, :, ::1] rot,
            double[:, :, ::1] middle, double[:, ::1] normal, double[::1] residual,
            unsigned char[::1] status):
    """Forward kinematics of modules on the assembly branch, with their poses.

    Newton (40 steps, backtracking) from ``initial`` or the symmetric module
    of the mean length; where it does not end on the branch (every angle in
    ``(pi/2, pi)``), continuation from the straight module.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    lengths : array, shape (b, 3)
        Actuator lengths ``(l1, l2, l3)``.
    initial : array, shape (b, 3)
        Start angles (rad; non-finite entries start at ``arccos(-1/3)``);
        not read if ``symmetric`` (any (b, 3) array, e.g. ``lengths``).
    symmetric : bool
        Start from the symmetric module of each row's mean length.
    theta, top : array, shape (b, 3)
        Outputs: face angles (rad), top centre ``Ot``.
    rot, middle : array, shape (b, 3, 3)
        Outputs: ``Q`` (top frame to bottom frame), middle nodes ``G_i`` (row ``i``).
    normal : array, shape (b, 3)
        Output: middle-plane normal ``U``.
    residual : array, shape (b,)
        Output: largest relative actuator-length error.
    status : array of uint8, shape (b,)
        Output: ``FORWARD_*`` per row; every output of a row is NaN unless 0.

    Returns
    -------
    int
        Index of the first row whose status is not 0, or -1.
    """
    cdef Py_ssize_t b = lengths.shape[0], i, first = -1
    cdef int st
    _check_p(p)
    for name, got in (("initial", initial.shape[0]), ("theta", theta.shape[0]), ("top", top.shape[0]), ("rot", rot.shape[0]),
                      ("middle", middle.shape[0]), ("normal", normal.shape[0]),
                      ("residual", residual.shape[0]), ("status", status.shape[0])):
        _check(name, got, b)
    with nogil:
        for i in range(b):
            st = _forward_angles(&p[0], &lengths[i, 0], &initial[i, 0], symmetric, True,
                                 &theta[i, 0])
            if st == 0 and not _pose(&p[0], &theta[i, 0], &top[i, 0], &rot[i, 0, 0],
                                     &middle[i, 0, 0], &normal[i, 0]):
                st = 3
            if st == 0:
                residual[i] = _length_residual(&middle[i, 0, 0], &lengths[i, 0])
            else:
                _fill_nan(&theta[i, 0], 3); _fill_nan(&top[i, 0], 3)
                _fill_nan(&rot[i, 0, 0], 9); _fill_nan(&middle[i, 0, 0], 9)
                _fill_nan(&normal[i, 0], 3); residual[i] = NAN
                if first < 0:
                    first = i
            status[i] = st
    return first


def pose(const double[::1] p, const double[:, ::1] theta, double[:, ::1] top,
         double[:, :, ::1] rot, double[:, :, ::1] middle, double[:, ::1] normal):
    """Pose of the top for face angles (rad), every row.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    theta : array, shape (b, 3)
    top, normal : array, shape (b, 3)
        Outputs ``Ot`` and ``U``.
    rot, middle : array, shape (b, 3, 3)
        Outputs ``Q`` and the middle nodes (row ``i``: ``G_i``).

    Returns
    -------
    int
        Index of the first row whose middle plane is degenerate (NaN frame), or -1.
    """
    cdef Py_ssize_t b = theta.shape[0], i, first = -1
    _check_p(p)
    _check("top", top.shape[0], b); _check("rot", rot.shape[0], b)
    _check("middle", middle.shape[0], b); _check("normal", normal.shape[0], b)
    with nogil:
        for i in range(b):
            if not _pose(&p[0], &theta[i, 0], &top[i, 0], &rot[i, 0, 0], &middle[i, 0, 0],
                         &normal[i, 0]) and first < 0:
                first = i
    return first


def length_residual(const double[::1] p, const double[:, ::1] theta,
                    const double[:, ::1] lengths, double[::1] out):
    """Largest relative actuator-length error of face angles ``theta`` (b, 3) into ``out`` (b,)."""
    cdef Py_ssize_t b = theta.shape[0], i
    cdef double cs[6]
    cdef double g[9]
    _check_p(p); _check("lengths", lengths.shape[0], b); _check("out", out.shape[0], b)
    with nogil:
        for i in range(b):
            _trig(&theta[i, 0], cs)
            _middle_nodes(&p[0], cs, g)
            out[i] = _length_residual(g, &lengths[i, 0])


def inverse(const double[::1] p, const double[:, ::1] top, double[:, ::1] lengths,
            double[:, ::1] theta, int64_t[::1] code):
    """Closed-form inverse kinematics of modules on the assembly branch.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    top : array, shape (b, 3)
        Top centres ``Ot`` in each module's local frame.
    lengths, theta : array, shape (b, 3)
        Outputs: actuator lengths ``(l1, l2, l3)`` and face angles (rad), NaN
        where unreachable.
    code : array of int64, shape (b,)
        Output: 0 reachable; 1 behind the base (``U . n0 <= 0``); ``2 + i``
        side ``i`` (0-based) has no real root in ``(0, pi)``.

    Returns
    -------
    int
        Index of the first unreachable row, or -1.
    """
    cdef Py_ssize_t b = top.shape[0], i, first = -1
    cdef double cs[6]
    cdef int c, m
    _check_p(p); _check("lengths", lengths.shape[0], b)
    _check("theta", theta.shape[0], b); _check("code", code.shape[0], b)
    with nogil:
        for i in range(b):
            c = _inverse_cs(&p[0], &top[i, 0], cs)
            code[i] = c
            if c == 0:
                _lengths_from_cs(&p[0], cs, &lengths[i, 0])
                for m in range(3):
                    theta[i, m] = atan2(cs[3 + m], cs[m])
            else:
                _fill_nan(&lengths[i, 0], 3); _fill_nan(&theta[i, 0], 3)
                if first < 0:
                    first = i
    return first


def derivatives(const double[::1] p, const double[:, ::1] lengths, const double[:, ::1] theta,
                double[:, :, ::1] angles, double[:, :, :, ::1] middle,
                double[:, :, :, ::1] offset, double[:, :, ::1] normal, double[:, :, ::1] top,
                double[:, :, ::1] omega):
    """Analytic derivatives of modules' poses w.r.t. their actuators (local frames).

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    lengths, theta : array, shape (b, 3)
        Actuator lengths and the matching face angles (rad).
    angles : array, shape (b, 3, 3)
        Output ``dtheta_m / dl_k`` (m, k), rad per length.
    middle, offset : array, shape (b, 3, 3, 3)
        Outputs ``dG_m / dl_k`` and ``dH_m / dl_k`` (node, coord, k).
    normal, top, omega : array, shape (b, 3, 3)
        Outputs ``dU / dl_k``, ``dOt / dl_k`` and the top frame's angular
        velocity per unit rate of actuator k (coord, k).

    Returns
    -------
    int
        Index of the first row whose closure Jacobian or middle plane is
        degenerate (all its outputs NaN), or -1.
    """
    cdef Py_ssize_t b = lengths.shape[0], i, first = -1
    _check_p(p)
    for name, got in (("theta", theta.shape[0]), ("angles", angles.shape[0]),
                      ("middle", middle.shape[0]), ("offset", offset.shape[0]),
                      ("normal", normal.shape[0]), ("top", top.shape[0]),
                      ("omega", omega.shape[0])):
        _check(name, got, b)
    with nogil:
        for i in range(b):
            if not _module_derivatives(&p[0], &lengths[i, 0], &theta[i, 0], &angles[i, 0, 0],
                                       &normal[i, 0, 0], &top[i, 0, 0], &omega[i, 0, 0],
                                       &middle[i, 0, 0, 0], &offset[i, 0, 0, 0]):
                _fill_nan(&angles[i, 0, 0], 9); _fill_nan(&normal[i, 0, 0], 9)
                _fill_nan(&top[i, 0, 0], 9); _fill_nan(&omega[i, 0, 0], 9)
                _fill_nan(&middle[i, 0, 0, 0], 27); _fill_nan(&offset[i, 0, 0, 0], 27)
                if first < 0:
                    first = i
    return first


# ---------------------------------------------------------------- chains, batched
cdef inline void _compose(const double* base, const double* parent, const double* top,
                          const double* q, double* node, double* rot) noexcept nogil:
    """``O_i = O_{i-1} + R_{i-1} Ot`` and ``R_i = R_{i-1} Q`` (row-major 3 x 3)."""
    cdef int a, b, c
    cdef double acc
    for a in range(3):
        acc = base[a]
        for c in range(3):
            acc += parent[3 * a + c] * top[c]
        node[a] = acc
        for b in range(3):
            acc = 0.0
            for c in range(3):
                acc += parent[3 * a + c] * q[3 * c + b]
            rot[3 * a + b] = acc


cdef double IDENTITY[9]
IDENTITY[:] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
cdef double ORIGIN[3]
ORIGIN[:] = [0.0, 0.0, 0.0]


cdef int _check_chain_outputs(const double[:, :, ::1] act, const double[:, :, ::1] initial,
                              double[:, :, ::1] theta, double[:, :, ::1] nodes,
                              double[:, :, :, ::1] rots, double[::1] residual) except -1:
    """The shapes (b, n, ...) of a chain batch's forward kinematics arrays, as ``act``'s."""
    cdef Py_ssize_t b = act.shape[0], n = act.shape[1]
    for name, got in (("initial", initial.shape[0]), ("theta", theta.shape[0]),
                      ("nodes", nodes.shape[0]), ("rots", rots.shape[0]),
                      ("residual", residual.shape[0])):
        _check(name, got, b)
    for name, got in (("initial", initial.shape[1]), ("theta", theta.shape[1]),
                      ("nodes", nodes.shape[1]), ("rots", rots.shape[1])):
        _check(name + " (modules)", got, n)
    return 0


def chain_fk(const double[::1] p, const double[:, :, ::1] act, const double[:, :, ::1] initial,
             bint symmetric, double[:, :, ::1] theta, double[:, :, ::1] nodes,
             double[:, :, :, ::1] rots, double[::1] residual, unsigned char[:, ::1] status):
    """Forward kinematics of chains: each module on the assembly branch, then the frames.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    act : array, shape (b, n, 3)
        Actuator lengths of each module, module 1 first.
    initial : array, shape (b, n, 3)
        Newton start angles (rad), not read if ``symmetric`` (pass ``act``).
    symmetric : bool
        Start each module from the symmetric module of its mean length.
    theta, nodes : array, shape (b, n, 3)
        Outputs: face angles (rad) and world top centres ``O_1 .. O_n``.
    rots : array, shape (b, n, 3, 3)
        Output: world rotations ``R_1 .. R_n``.
    residual : array, shape (b,)
        Output: largest relative actuator-length error over the modules.
    status : array of uint8, shape (b, n)
        Output: the ``FORWARD_*`` status of every module; a chain with a bad
        module has NaN outputs.

    Returns
    -------
    int
        Flat index ``chain * n + module`` of the first bad module, or -1.
    """
    cdef Py_ssize_t b = act.shape[0], n = act.shape[1], c, bad, first = -1
    _check_p(p)
    _check_chain_outputs(act, initial, theta, nodes, rots, residual)
    _check("status", status.shape[0], b)
    _check("status (modules)", status.shape[1], n)
    with nogil:
        for c in range(b):
            bad = _chain_fk_one(&p[0], &act[c, 0, 0], &initial[c, 0, 0], symmetric, n,
                                &theta[c, 0, 0], &nodes[c, 0, 0], &rots[c, 0, 0, 0],
                                &residual[c], &status[c, 0])
            if bad >= 0 and first < 0:
                first = c * n + bad
    return first


cdef Py_ssize_t _chain_fk_one(const double* p, const double* act, const double* initial,
                              bint symmetric, Py_ssize_t n, double* theta, double* nodes,
                              double* rots, double* residual, unsigned char* status) noexcept nogil:
    """One chain of :func:`chain_fk` (row-major (n, 3) and (n, 3, 3) blocks); first bad module or -1."""
    return _chain_fk_core(p, act, initial, symmetric, True, n, theta, nodes, rots, residual,
                          status)


cdef Py_ssize_t _chain_fk_core(const double* p, const double* act, const double* initial,
                               bint symmetric, bint continuation, Py_ssize_t n, double* theta,
                               double* nodes, double* rots, double* residual,
                               unsigned char* status) noexcept nogil:
    """:func:`_chain_fk_one`, with or without continuation; ``status`` may be NULL."""
    cdef Py_ssize_t i, first = -1
    cdef double top[3]
    cdef double q[9]
    cdef double g[9]
    cdef double u[3]
    cdef double res = 0.0, err
    cdef int st
    for i in range(n):
        st = _forward_angles(p, &act[3 * i], &initial[3 * i], symmetric, continuation,
                             &theta[3 * i])
        if st == 0 and not _pose(p, &theta[3 * i], top, q, g, u):
            st = 3
        if status != NULL:
            status[i] = st
        if st != 0:
            if first < 0:
                first = i
            continue
        err = _length_residual(g, &act[3 * i])
        res = _max3(res, err, err)
        if i == 0:
            _compose(ORIGIN, IDENTITY, top, q, &nodes[0], &rots[0])
        else:
            _compose(&nodes[3 * (i - 1)], &rots[9 * (i - 1)], top, q, &nodes[3 * i], &rots[9 * i])
    if first >= 0:
        _fill_nan(theta, 3 * n); _fill_nan(nodes, 3 * n); _fill_nan(rots, 9 * n); res = NAN
    residual[0] = res
    return first


cdef void _frame_step(const double* prev, const double* base, const double* node,
                      double* top, double* rot) noexcept nogil:
    """One module of :func:`chain_frames`: ``Ot_i`` and ``R_i`` from ``R_{i-1}``, ``O_{i-1}``, ``O_i``.

    ``prev``, ``rot`` row-major (3, 3); ``base``, ``node``, ``top`` (3,).
    """
    cdef double d[3]
    cdef double w[3]
    cdef double norm, dot
    cdef int a, k
    for a in range(3):
        d[a] = node[a] - base[a]
    for a in range(3):  # R_{i-1}^T d
        top[a] = prev[a] * d[0] + prev[3 + a] * d[1] + prev[6 + a] * d[2]
    norm = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    for a in range(3):
        d[a] = d[a] / norm  # NaN for a repeated node, as numpy
    for k in range(3):  # w_k = u . R_{i-1}[:, k]
        w[k] = d[0] * prev[k] + d[1] * prev[3 + k] + d[2] * prev[6 + k]
    for a in range(3):
        for k in range(3):
            dot = prev[3 * a + k] - 2.0 * d[a] * w[k]
            rot[3 * a + k] = -dot if k == 0 else dot


def chain_frames(const double[:, :, ::1] nodes, double[:, :, ::1] tops, double[:, :, :, ::1] rots):
    """Each module's top centre in its local frame, and the world rotations, from node positions.

    ``R_i = (I - 2 u_i u_i^T) R_{i-1} diag(-1, 1, 1)`` with ``u_i`` the unit
    vector from ``O_{i-1}`` to ``O_i`` (the full rotation, twist included);
    ``Ot_i = R_{i-1}^T (O_i - O_{i-1})``. A repeated node gives NaN from there on.

    Parameters
    ----------
    nodes : array, shape (b, n, 3)
        World positions ``O_1 .. O_n``.
    tops : array, shape (b, n, 3)
        Output: local top centres.
    rots : array, shape (b, n, 3, 3)
        Output: world rotations ``R_1 .. R_n``.
    """
    cdef Py_ssize_t b = nodes.shape[0], n = nodes.shape[1], c, i
    _check("tops", tops.shape[0], b); _check("rots", rots.shape[0], b)
    _check("tops (modules)", tops.shape[1], n); _check("rots (modules)", rots.shape[1], n)
    with nogil:
        for c in range(b):
            for i in range(n):
                if i == 0:
                    _frame_step(IDENTITY, ORIGIN, &nodes[c, 0, 0], &tops[c, 0, 0],
                                &rots[c, 0, 0, 0])
                else:
                    _frame_step(&rots[c, i - 1, 0, 0], &nodes[c, i - 1, 0], &nodes[c, i, 0],
                                &tops[c, i, 0], &rots[c, i, 0, 0])


def chain_joints(const double[::1] p, const double[:, :, ::1] theta,
                 const double[:, :, ::1] nodes, const double[:, :, :, ::1] rots,
                 double[:, :, ::1] points, double[:, :, :, ::1] parent):
    """Every joint of chain configurations in the world frame.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    theta, nodes : array, shape (b, n, 3)
        Face angles (rad) and world top centres ``O_1 .. O_n``.
    rots : array, shape (b, n, 3, 3)
        World rotations ``R_1 .. R_n``.
    points : array, shape (b, 9 n + 3, 3)
        Output: the vertices ``O_t + R_t V_a`` of triangles ``t = 0 .. n``,
        the middle nodes ``G_{i,j} = O_{i-1} + R_{i-1} G_j``, and the top-half
        joints ``H_{i,j} = G_{i,j} + s R_{i-1} U_i``, in that order.
    parent : array, shape (b, n, 3, 3)
        Output: ``R_0 = I .. R_{n-1}``, the bottom frame of each module.
    """
    cdef Py_ssize_t b = theta.shape[0], n = theta.shape[1], c
    _check_p(p)
    for name, got in (("nodes", nodes.shape[0]), ("rots", rots.shape[0]),
                      ("points", points.shape[0]), ("parent", parent.shape[0])):
        _check(name, got, b)
    for name, got in (("nodes", nodes.shape[1]), ("rots", rots.shape[1]),
                      ("points", points.shape[1]), ("parent", parent.shape[1])):
        _check(name + " (second axis)", got, 9 * n + 3 if name == "points" else n)
    with nogil:
        for c in range(b):
            _chain_joints_one(&p[0], &theta[c, 0, 0], &nodes[c, 0, 0], &rots[c, 0, 0, 0], n,
                              &points[c, 0, 0], &parent[c, 0, 0, 0])


cdef void _chain_joints_one(const double* p, const double* theta, const double* nodes,
                            const double* rots, Py_ssize_t n, double* points,
                            double* parent) noexcept nogil:
    """One chain of :func:`chain_joints` (row-major blocks, ``points`` (9 n + 3, 3))."""
    cdef Py_ssize_t t
    cdef double top[3]
    cdef double q[9]
    cdef double g[9]
    cdef double u[3]
    cdef double s = p[I_OFFSET], acc, uw
    cdef const double* rot
    cdef const double* base
    cdef int a, m, k
    for t in range(n + 1):
        if t == 0:
            rot = &IDENTITY[0]
        else:
            rot = &rots[9 * (t - 1)]
        if t == 0:
            base = &ORIGIN[0]
        else:
            base = &nodes[3 * (t - 1)]
        for m in range(3):
            for a in range(3):
                acc = base[a]
                for k in range(3):
                    acc += rot[3 * a + k] * p[I_VERT + 3 * m + k]
                points[3 * (3 * t + m) + a] = acc
        if t == n:
            break
        for a in range(9):
            parent[9 * t + a] = rot[a]
        _pose(p, &theta[3 * t], top, q, g, u)
        for a in range(3):
            uw = rot[3 * a] * u[0] + rot[3 * a + 1] * u[1] + rot[3 * a + 2] * u[2]
            for m in range(3):
                acc = base[a]
                for k in range(3):
                    acc += rot[3 * a + k] * g[3 * m + k]
                points[3 * (3 * (n + 1) + 3 * t + m) + a] = acc
                points[3 * (3 * (n + 1) + 3 * n + 3 * t + m) + a] = acc + s * uw


def chain_jacobian(const double[::1] p, const double[:, :, ::1] act,
                   const double[:, :, ::1] theta, const double[:, :, ::1] nodes,
                   const double[:, :, :, ::1] rots, double[:, :, ::1] jac):
    """Jacobians of the tip pose w.r.t. every actuator, world frame.

    A rotation ``omega`` of module ``i``'s top frame moves the tip by
    ``omega x (O_n - O_i)``.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    act, theta, nodes : array, shape (b, n, 3)
        Actuator lengths, the matching face angles (rad), world top centres.
    rots : array, shape (b, n, 3, 3)
        World rotations ``R_1 .. R_n``.
    jac : array, shape (b, 6, 3 n)
        Output: rows 0-2 the tip velocity, rows 3-5 the tip angular velocity;
        column ``3 i + k`` is actuator ``k`` of module ``i``.

    Returns
    -------
    int
        Index of the first chain with a degenerate module (NaN columns), or -1.
    """
    cdef Py_ssize_t b = act.shape[0], n = act.shape[1], c, i, first = -1
    cdef double dth[9]
    cdef double du[9]
    cdef double dtop[9]
    cdef double omega[9]
    cdef double dg[27]
    cdef double dh[27]
    cdef double lever[3]
    cdef double wp[3]
    cdef double wr[3]
    cdef const double* par
    cdef int a, k, m
    _check_p(p)
    for name, got in (("theta", theta.shape[0]), ("nodes", nodes.shape[0]),
                      ("rots", rots.shape[0]), ("jac", jac.shape[0])):
        _check(name, got, b)
    for name, got in (("theta", theta.shape[1]), ("nodes", nodes.shape[1]),
                      ("rots", rots.shape[1])):
        _check(name + " (modules)", got, n)
    _check("jac (rows)", jac.shape[1], 6); _check("jac (columns)", jac.shape[2], 3 * n)
    with nogil:
        for c in range(b):
            for i in range(n):
                if i == 0:
                    par = &IDENTITY[0]
                else:
                    par = &rots[c, i - 1, 0, 0]
                if not _module_derivatives(&p[0], &act[c, i, 0], &theta[c, i, 0], dth, du,
                                           dtop, omega, dg, dh):
                    _fill_nan(dtop, 9); _fill_nan(omega, 9)
                    if first < 0:
                        first = c
                for a in range(3):
                    lever[a] = nodes[c, n - 1, a] - nodes[c, i, a]
                for k in range(3):
                    for a in range(3):
                        wp[a] = 0.0; wr[a] = 0.0
                        for m in range(3):
                            wp[a] += par[3 * a + m] * dtop[3 * m + k]
                            wr[a] += par[3 * a + m] * omega[3 * m + k]
                    jac[c, 0, 3 * i + k] = wp[0] + wr[1] * lever[2] - wr[2] * lever[1]
                    jac[c, 1, 3 * i + k] = wp[1] + wr[2] * lever[0] - wr[0] * lever[2]
                    jac[c, 2, 3 * i + k] = wp[2] + wr[0] * lever[1] - wr[1] * lever[0]
                    jac[c, 3, 3 * i + k] = wr[0]
                    jac[c, 4, 3 * i + k] = wr[1]
                    jac[c, 5, 3 * i + k] = wr[2]
    return first


# ---------------------------------------------------------------- the closure equations, batched
def closure(const double[::1] p, const double[:, ::1] theta, const double[:, ::1] lengths,
            double[:, ::1] out):
    """Closure residuals ``F_k`` (length units squared) of face angles ``theta`` (b, 3), rad.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    theta, lengths : array, shape (b, 3)
    out : array, shape (b, 3)
        Output ``F_k`` (column ``k``: actuator ``k``, coupling angles ``k`` and ``k + 1``).
    """
    cdef Py_ssize_t b = theta.shape[0], i
    cdef double cs[6]
    cdef int k, j
    _check_p(p); _check("lengths", lengths.shape[0], b); _check("out", out.shape[0], b)
    with nogil:
        for i in range(b):
            _trig(&theta[i, 0], cs)
            for k in range(3):
                j = (k + 1) % 3
                out[i, k] = _closure(&p[0], cs[k], cs[3 + k], cs[j], cs[3 + j], lengths[i, k])


def closure_jacobian(const double[::1] p, const double[:, ::1] theta, double[:, :, ::1] out):
    """``dF_k / dtheta_m`` (b, 3, 3) of face angles ``theta`` (b, 3): cyclic bidiagonal."""
    cdef Py_ssize_t b = theta.shape[0], i
    cdef double cs[6]
    cdef int k, j, m
    _check_p(p); _check("out", out.shape[0], b)
    with nogil:
        for i in range(b):
            _trig(&theta[i, 0], cs)
            for k in range(3):
                j = (k + 1) % 3
                for m in range(3):
                    out[i, k, m] = 0.0
                _closure_partials(&p[0], cs[k], cs[3 + k], cs[j], cs[3 + j], &out[i, k, k],
                                  &out[i, k, j])


def symmetric_angle(const double[::1] p, const double[::1] length, double[::1] out):
    """Face angle (rad) of the symmetric module with every actuator ``length`` (b,); NaN if none.

    Solves ``12 N^2 c^2 - 24 N r c + (K - 8 N^2) = 0``, ``K = 8 l^2 - l0^2 - 4 length^2``,
    on the branch ``theta > 90 deg``.
    """
    cdef Py_ssize_t b = length.shape[0], i
    _check_p(p); _check("out", out.shape[0], b)
    with nogil:
        for i in range(b):
            out[i] = _symmetric_angle(&p[0], length[i])


# ---------------------------------------------------------------- one configuration, for the planner
cdef bint _chain_state_core(const double* p, const double* act, const double* theta0,
                            bint symmetric, Py_ssize_t n, double* theta, double* nodes,
                            double* rots, double* parent, double* points,
                            double* residual) noexcept nogil:
    """Forward kinematics by Newton from ``theta0`` (no continuation), then every joint.

    Layouts in ``kinematics.pxd``. False (outputs NaN) if a module cannot be
    assembled or its Newton misses the assembly branch.
    """
    if _chain_fk_core(p, act, theta0, symmetric, False, n, theta, nodes, rots, residual,
                      NULL) >= 0:
        _fill_nan(parent, 9 * n); _fill_nan(points, 3 * (9 * n + 3))
        return False
    _chain_joints_one(p, theta, nodes, rots, n, points, parent)
    return True


cdef bint _chain_derivatives_core(const double* p, const double* act, const double* theta,
                                  Py_ssize_t n, double* dtop, double* omega, double* dg,
                                  double* dh) noexcept nogil:
    """:func:`_module_first` of every module; a degenerate module's outputs NaN (then False)."""
    cdef ModuleFirst w
    cdef Py_ssize_t i
    cdef bint ok = True
    for i in range(n):
        if not _module_first(p, &act[3 * i], &theta[3 * i], &w, &dtop[9 * i], &omega[9 * i],
                             &dg[27 * i], &dh[27 * i]):
            ok = False
            _fill_nan(&dtop[9 * i], 9); _fill_nan(&omega[9 * i], 9)
            _fill_nan(&dg[27 * i], 27); _fill_nan(&dh[27 * i], 27)
    return ok


cdef bint _chain_second_core(const double* p, const double* act, const double* theta,
                             Py_ssize_t n, double* d2top, double* domega, double* d2g,
                             double* d2h) noexcept nogil:
    """:func:`_module_second` of every module; a degenerate module's outputs NaN (then False)."""
    cdef Py_ssize_t i
    cdef bint ok = True
    for i in range(n):
        if not _module_second(p, &act[3 * i], &theta[3 * i], &d2top[27 * i], &domega[27 * i],
                              &d2g[81 * i], &d2h[81 * i]):
            ok = False
            _fill_nan(&d2top[27 * i], 27); _fill_nan(&domega[27 * i], 27)
            _fill_nan(&d2g[81 * i], 81); _fill_nan(&d2h[81 * i], 81)
    return ok


def chain_state(const double[::1] p, const double[:, :, ::1] act,
                const double[:, :, ::1] initial, bint symmetric, double[:, :, ::1] theta,
                double[:, :, ::1] nodes, double[:, :, :, ::1] rots, double[:, :, :, ::1] parent,
                double[:, :, ::1] points, double[::1] residual, unsigned char[::1] ok):
    """Forward kinematics by Newton alone (no continuation) and every joint of chains.

    The planner's evaluation of a configuration near the previous one: each
    module's Newton (40 steps, backtracking) from ``initial``, accepted only
    on the assembly branch (every angle in ``(pi/2, pi)``); then the frames of
    :func:`chain_fk` and the joints of :func:`chain_joints`.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    act : array, shape (b, n, 3)
        Actuator lengths of each module, module 1 first.
    initial : array, shape (b, n, 3)
        Newton start angles (rad; non-finite entries start at ``arccos(-1/3)``),
        not read if ``symmetric`` (pass ``act``).
    symmetric : bool
        Start each module from the symmetric module of its mean length.
    theta, nodes : array, shape (b, n, 3)
        Outputs: face angles (rad) and world top centres ``O_1 .. O_n``.
    rots, parent : array, shape (b, n, 3, 3)
        Outputs: world rotations ``R_1 .. R_n`` and ``R_0 = I .. R_{n-1}``.
    points : array, shape (b, 9 n + 3, 3)
        Output: every joint, in the order of :func:`chain_joints`.
    residual : array, shape (b,)
        Output: largest relative actuator-length error over the modules.
    ok : array of uint8, shape (b,)
        Output: 0 where a module cannot be assembled or its Newton misses the
        branch (that chain's outputs NaN), else 1.

    Returns
    -------
    int
        Index of the first chain that failed, or -1.
    """
    cdef Py_ssize_t b = act.shape[0], n = act.shape[1], c, first = -1
    _check_p(p)
    _check_chain_outputs(act, initial, theta, nodes, rots, residual)
    for name, got in (("parent", parent.shape[0]), ("points", points.shape[0]),
                      ("ok", ok.shape[0])):
        _check(name, got, b)
    _check("parent (modules)", parent.shape[1], n)
    _check("points (joints)", points.shape[1], 9 * n + 3)
    with nogil:
        for c in range(b):
            ok[c] = _chain_state_core(&p[0], &act[c, 0, 0], &initial[c, 0, 0], symmetric, n,
                                      &theta[c, 0, 0], &nodes[c, 0, 0], &rots[c, 0, 0, 0],
                                      &parent[c, 0, 0, 0], &points[c, 0, 0], &residual[c])
            if not ok[c] and first < 0:
                first = c
    return first


def second(const double[::1] p, const double[:, ::1] lengths, const double[:, ::1] theta,
           double[:, :, :, ::1] top, double[:, :, :, ::1] omega, double[:, :, :, :, ::1] middle,
           double[:, :, :, :, ::1] offset):
    """Exact second derivatives of modules' poses w.r.t. their actuators (local frames).

    ``theta_{,ab}`` from ``dF/dtheta . theta_{,ab} = -(d^2F/dtheta^2)[theta_{,a},
    theta_{,b}] + 8 delta_{ka} delta_{kb}``, then the first-derivative formulas
    differentiated once more (``d^2 G``, ``d^2 w``, ``d^2 U``, ``d^2 Ot``,
    ``d omega``, ``d^2 H = d^2 G + s d^2 U``).

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    lengths, theta : array, shape (b, 3)
        Actuator lengths and the matching face angles (rad).
    top, omega : array, shape (b, 3, 3, 3)
        Outputs ``d^2 Ot / dl_a dl_b`` (length per length^2) and ``d omega_b /
        dl_a`` (rad per length^2), indexed ``(row, a, coord, b)``.
    middle, offset : array, shape (b, 3, 3, 3, 3)
        Outputs ``d^2 G_m / dl_a dl_b`` and ``d^2 H_m / dl_a dl_b``,
        ``(row, a, node, coord, b)``.

    Returns
    -------
    int
        Index of the first row whose closure Jacobian or middle plane is
        degenerate (its outputs NaN), or -1.
    """
    cdef Py_ssize_t b = lengths.shape[0], i, first = -1
    _check_p(p)
    for name, got in (("theta", theta.shape[0]), ("top", top.shape[0]),
                      ("omega", omega.shape[0]), ("middle", middle.shape[0]),
                      ("offset", offset.shape[0])):
        _check(name, got, b)
    with nogil:
        for i in range(b):
            if not _chain_second_core(&p[0], &lengths[i, 0], &theta[i, 0], 1, &top[i, 0, 0, 0],
                                      &omega[i, 0, 0, 0], &middle[i, 0, 0, 0, 0],
                                      &offset[i, 0, 0, 0, 0]) and first < 0:
                first = i
    return first
