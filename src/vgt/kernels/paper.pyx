# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""The paper method's kernels, compiled ahead of use: closed form, certificate, ik verdict.

Imports nothing from ``vgt`` (the bottom layer, below the core).

One call of ``vgt.plan(method="paper", solver="fast")`` on a 3-module chain
is a few hundred floating-point operations; these kernels do the arithmetic
of one plan in one compiled call each:

- :func:`closed_form_certificate`: the equal-weight optimum of problem (17)
  without obstacles (:func:`equal_weight_closed_form`, straight or folded)
  with its explicit multipliers and its KKT certificate;
- :func:`batch_closed_form_certificate`: the same for many targets, the loop
  in C (``vgt.planning.paper.batch.solve_paper_batch``);
- :class:`Problem17`: problem (17) itself, the one run-time copy of its
  formulas -- objective, constraints, Jacobian (products and dense),
  Lagrangian gradient and tridiagonal Hessians, and the interior point's
  banded Newton matrix with its LAPACK Cholesky (``PaperProblem`` and
  ``vgt.planning.paper.ipm.BandedPaperModel`` call it);
- :func:`kkt_certificate`: the KKT parts and objective of any point, the
  one place they are computed, on the same cdef cores (``PaperProblem.kkt_components``
  and ``PaperProblem.kkt_certificate`` call it);
- :func:`single_contact_candidates`: the single-contact closed forms (one
  node on one sphere, free rods in closed form, pooled rods by Newton on a
  4-unknown Lagrange system); :func:`best_single_contact` the certified best;
- :func:`chain_ik_stroke`: the chain's inverse kinematics (the frames and
  the one-module inverse of ``vgt.kernels.kinematics``, cimported) and the
  smallest stroke margin.

Problem data: ``n`` nodes, ``nb`` spheres, ``m = n + 1 + n nb`` constraint
rows in ``PaperProblem``'s order (``g_1 = rod_max^2 - ls_n^2``, ``g_2 =
ls_1^2 - rod_min^2``, ordering ``ls_{i+1}^2 - ls_i^2``, then sphere ``b``'s
rows ``|O_i - c_b|^2 - R_b^2``, ``i = 1..n``). Lengths in the problem's unit.
Arrays C-contiguous float64, outputs allocated by the caller; mismatched
shapes raise ``ValueError``, nothing else raises: where a division by zero
would occur a kernel reports "no candidate" or "unreachable" instead.

Formulas (``D_i = O_i - O_{i-1}``, ``O_0 = 0``, ``r = S_t - O_n``):

- stationarity at node ``i``: ``G_i - G_{i+1} - 2 sum_b lam_{b,i} (O_i - c_b)``
  (``- 2 r`` at the last node) with ``G_i = 2 (k_i + dnu_i) D_i``, ``dnu_i =
  lam[2 + i] - lam[1 + i]`` (0-based, ``lam[0] - lam[n]`` for the last rod);
- equal weights ``k``: ``L = clip(|S_t| / (n + k), rod_min, rod_max)``,
  ``c = k - (|S_t| - n L) / L``, ``mu = max(n c, 0)``, rows ``mu - n c``,
  ``mu``, ``mu - c i``; folded (``|S_t| < n rod_min``): rods ``a u + h (cos
  phi_i v_1 + sin phi_i v_2)``, ``a = |S_t| / n``, ``h = sqrt(rod_min^2 -
  a^2)``, ``phi_i = 2 pi i / n``, rows ``0, n k, (n - i) k``;
- single contact at node ``j`` on sphere ``b``: ``P = c + R (Q - c) / |Q -
  c|``, ``Q = j L u``; pooled rods minimise ``F(P) = k n a^2 + (|S_t - P| - m
  a)^2``, ``a = |P| / j``, ``m = n - j``, on the sphere.
"""

from libc.math cimport INFINITY, NAN, cos, fabs, sin, sqrt
from libc.stdlib cimport free, malloc
from scipy.linalg.cython_lapack cimport dpbtrf, dpbtrs

from .kinematics cimport _check_p, _frame_step, _inverse_cs, _lengths_from_cs

cdef double PI = 3.141592653589793
cdef double IDENTITY[9]
IDENTITY[:] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
cdef double ORIGIN[3]
ORIGIN[:] = [0.0, 0.0, 0.0]


cdef struct Model:
    int n
    int nb
    const double* w  # weights (n,)
    double rod_min
    double rod_max
    const double* c  # sphere centres (nb, 3)
    const double* R  # sphere radii (nb,)


# ---------------------------------------------------------------- checks of the arguments
cdef int _check(str name, Py_ssize_t got, Py_ssize_t want) except -1:
    if got != want:
        raise ValueError(f"{name}: expected {want}, got {got}")
    return 0


cdef int _model(Model* M, const double[::1] weights, double rod_min, double rod_max,
                const double[:, ::1] centers, const double[::1] radii) except -1:
    if weights.shape[0] < 1:
        raise ValueError("weights: expected at least one node, got 0")
    _check("radii (spheres)", radii.shape[0], centers.shape[0])
    _check("centers (columns)", centers.shape[1], 3)
    M.n = <int>weights.shape[0]
    M.nb = <int>radii.shape[0]
    M.w = &weights[0]
    M.rod_min = rod_min
    M.rod_max = rod_max
    M.c = &centers[0, 0] if M.nb else NULL
    M.R = &radii[0] if M.nb else NULL
    return 0


cdef int _check_point(const Model* M, const double[:, ::1] x, const double[::1] lam,
                      const double[::1] target) except -1:
    _check("x (nodes)", x.shape[0], M.n)
    _check("x (columns)", x.shape[1], 3)
    _check("lam (rows)", lam.shape[0], M.n + 1 + M.n * M.nb)
    _check("target", target.shape[0], 3)
    return 0


# ---------------------------------------------------------------- problem (17)
cdef inline void _rod(const double* x, int i, double* d) noexcept nogil:
    """``D_i = O_i - O_{i-1}`` into ``d`` (3,) (0-based ``i``, ``O_{-1}`` the base)."""
    d[0] = x[3 * i]; d[1] = x[3 * i + 1]; d[2] = x[3 * i + 2]
    if i > 0:
        d[0] -= x[3 * i - 3]; d[1] -= x[3 * i - 2]; d[2] -= x[3 * i - 1]


cdef inline double _rod_sq(const double* x, int i) noexcept nogil:
    """``ls_i^2 = |D_i|^2``."""
    cdef double d[3]
    _rod(x, i, d)
    return d[0] * d[0] + d[1] * d[1] + d[2] * d[2]


cdef inline double _rod_multiplier(const double* lam, int n, int i) noexcept nogil:
    """``dnu_i = -(C^T lam_rod)_i``: the rod rows' multipliers on ``ls_i^2`` (0-based ``i``)."""
    return lam[2 + i] - lam[1 + i] if i < n - 1 else lam[0] - lam[n]


cdef inline void _rod_force(const double* x, const double* lam, const double* w, int n, int i,
                            double* g) noexcept nogil:
    """``G_i = 2 (k_i + dnu_i) D_i`` of rod ``i`` into ``g`` (3,); ``w`` NULL: ``k_i = 0``."""
    cdef double d[3]
    _rod(x, i, d)
    cdef double s = 2.0 * ((w[i] if w != NULL else 0.0) + _rod_multiplier(lam, n, i))
    g[0] = s * d[0]; g[1] = s * d[1]; g[2] = s * d[2]


cdef double _objective(const Model* M, const double* x, const double* t) noexcept nogil:
    """``f = |S_t - O_n|^2 + sum_i k_i ls_i^2``."""
    cdef int n = M.n, i
    cdef double rx = t[0] - x[3 * n - 3], ry = t[1] - x[3 * n - 2], rz = t[2] - x[3 * n - 1]
    cdef double wls2 = 0.0
    for i in range(n):
        wls2 += M.w[i] * _rod_sq(x, i)
    return rx * rx + ry * ry + rz * rz + wls2


cdef inline double _sphere_row(const Model* M, const double* x, int b, int i,
                               double* e) noexcept nogil:
    """``e = O_i - c_b`` into ``e`` (3,); returns the row's value ``|e|^2 - R_b^2``."""
    e[0] = x[3 * i] - M.c[3 * b]
    e[1] = x[3 * i + 1] - M.c[3 * b + 1]
    e[2] = x[3 * i + 2] - M.c[3 * b + 2]
    return e[0] * e[0] + e[1] * e[1] + e[2] * e[2] - M.R[b] * M.R[b]


cdef void _constraints(const Model* M, const double* x, double* g) noexcept nogil:
    """``g`` (m,) at nodes ``x``: the rod rows, then one block of ``n`` rows per sphere."""
    cdef int n = M.n, i, b
    cdef double ls2, prev = 0.0
    cdef double e[3]
    g[0] = M.rod_max * M.rod_max - _rod_sq(x, n - 1)
    for i in range(n):
        ls2 = _rod_sq(x, i)
        g[1 + i] = ls2 - M.rod_min * M.rod_min if i == 0 else ls2 - prev
        prev = ls2
    for b in range(M.nb):
        for i in range(n):
            g[n + 1 + b * n + i] = _sphere_row(M, x, b, i, e)


cdef void _lagrangian_gradient(const Model* M, const double* x, const double* lam,
                               const double* t, bint objective, double* out) noexcept nogil:
    """``grad f - J^T lam`` (n, 3) at nodes ``x``; ``objective=False``: ``-J^T lam``.

    Node ``i`` gets ``G_i - G_{i+1}``, the sphere terms ``- 2 lam_{b,i} (O_i - c_b)``
    and, at the last node, ``- 2 (S_t - O_n)`` (with the objective).
    """
    cdef int n = M.n, i, b
    cdef double sx, sy, sz, mult
    cdef double gr[3]
    cdef double gn[3]
    cdef double e[3]
    cdef const double* w = M.w if objective else NULL
    _rod_force(x, lam, w, n, 0, gr)
    for i in range(n):
        sx = gr[0]; sy = gr[1]; sz = gr[2]
        if i < n - 1:
            _rod_force(x, lam, w, n, i + 1, gn)
            sx -= gn[0]; sy -= gn[1]; sz -= gn[2]
            gr[0] = gn[0]; gr[1] = gn[1]; gr[2] = gn[2]
        elif objective:
            sx -= 2.0 * (t[0] - x[3 * n - 3])
            sy -= 2.0 * (t[1] - x[3 * n - 2])
            sz -= 2.0 * (t[2] - x[3 * n - 1])
        for b in range(M.nb):
            _sphere_row(M, x, b, i, e)
            mult = 2.0 * lam[n + 1 + b * n + i]
            sx -= mult * e[0]; sy -= mult * e[1]; sz -= mult * e[2]
        out[3 * i] = sx; out[3 * i + 1] = sy; out[3 * i + 2] = sz


cdef inline int _kkt_work(const Model* M) noexcept nogil:
    """Length of :func:`_kkt`'s work array: ``m + 3 n`` doubles."""
    return 4 * M.n + 1 + M.n * M.nb


cdef enum:
    STACK_WORK = 64  # a work array of this many doubles fits on the stack (n = 3: 16)


cdef double* _work_array(const Model* M, double* stack) except NULL:
    """``stack`` if :func:`_kkt`'s work fits in ``STACK_WORK`` doubles, else a malloc (free it)."""
    if _kkt_work(M) <= STACK_WORK:
        return stack
    cdef double* work = <double*>malloc(_kkt_work(M) * sizeof(double))
    if work == NULL:
        raise MemoryError()
    return work


cdef void _kkt(const Model* M, const double* x, const double* lam, const double* t,
               double* work, double* out) noexcept nogil:
    """``out[0:5]`` = stationarity, complementarity, dual and primal infeasibility, ``f(x)``.

    ``work`` holds :func:`_kkt_work` doubles: ``g`` (:func:`_constraints`), then the
    Lagrangian gradient (:func:`_lagrangian_gradient`), of which these are the norms.
    """
    cdef int n = M.n, m = M.n + 1 + M.n * M.nb, j
    cdef double* g = work
    cdef double* st = work + m
    _constraints(M, x, g)
    _lagrangian_gradient(M, x, lam, t, True, st)
    cdef double gmin = g[0], comp = fabs(lam[0] * g[0]), stat = 0.0, lmin = lam[0]
    for j in range(1, m):
        gmin = g[j] if g[j] < gmin else gmin
        comp = _nanmax(comp, fabs(lam[j] * g[j]))
        lmin = lam[j] if lam[j] < lmin else lmin
    for j in range(3 * n):
        stat = _nanmax(stat, fabs(st[j]))
    out[0] = stat
    out[1] = comp
    out[2] = -lmin if lmin < 0 else 0.0
    out[3] = -gmin if gmin < 0 else 0.0
    out[4] = _objective(M, x, t)


cdef inline double _nanmax(double a, double b) noexcept nogil:
    """``max(a, b)`` as Python's ``max`` (NaN in ``b`` is kept only if it comes first)."""
    return b if b > a else a


cdef inline bint _is_certified(const double* parts, double kkt_tol, double rod_max,
                               double feas_tol) noexcept nogil:
    """The certificate test of ``vgt.planning.paper.fast.solve_paper_fast``."""
    return (parts[0] <= kkt_tol * rod_max and parts[1] <= kkt_tol * rod_max * rod_max
            and parts[2] <= kkt_tol and parts[3] <= feas_tol)


def kkt_certificate(const double[:, ::1] x, const double[::1] lam, const double[::1] target,
                    const double[::1] weights, double rod_min, double rod_max,
                    const double[:, ::1] centers, const double[::1] radii):
    """KKT parts and objective of problem (17) at nodes ``x`` with multipliers ``lam``.

    Parameters
    ----------
    x : array, shape (n, 3)
        Node positions ``O_1..O_n`` (length unit).
    lam : array, shape (m,)
        Multipliers of ``g >= 0`` (dimensionless).
    target : array, shape (3,)
    weights : array, shape (n,)
    rod_min, rod_max : float
        Rod length bounds (length unit).
    centers : array, shape (nb, 3)
    radii : array, shape (nb,)

    Returns
    -------
    (stationarity, complementarity, dual_infeasibility, primal_infeasibility, objective)
        As ``PaperProblem.kkt_components`` defines them (length unit, length
        unit squared, dimensionless, length unit squared), and ``f(x)``.
    """
    cdef Model M
    cdef double out[5]
    cdef double stack[STACK_WORK]
    _model(&M, weights, rod_min, rod_max, centers, radii)
    _check_point(&M, x, lam, target)
    cdef double* work = _work_array(&M, stack)
    with nogil:
        _kkt(&M, &x[0, 0], &lam[0], &target[0], work, out)
    if work != stack:
        free(work)
    return out[0], out[1], out[2], out[3], out[4]


# ---------------------------------------------------------------- problem (17), held
cdef class Problem17:
    """Problem (17)'s data, held for the solvers' repeated evaluations (one copy, owned).

    The functions of (17) and their derivatives on the cdef cores above, the ones
    the certificate uses (``_constraints``, ``_lagrangian_gradient``,
    ``_objective``): ``vgt.planning.paper.ipm.BandedPaperModel`` (the interior
    point, in scaled units) and ``PaperProblem`` (Algorithm 1, the caller's unit)
    call them. It keeps (does not copy) ``weights``, ``centers`` and ``radii``.
    Outputs are allocated by the caller; shapes are checked (``ValueError``).
    ``m = n + 1 + n nb`` rows in ``PaperProblem``'s order.

    Parameters
    ----------
    target : array, shape (3,)
    weights : array, shape (n,)
    rod_min, rod_max : float
        Rod length bounds (length unit).
    centers : array, shape (nb, 3)
    radii : array, shape (nb,)
    """

    cdef Model M
    cdef double t[3]
    cdef const double[::1] _w, _R  # the arrays M points into: shared with the caller, not copied
    cdef const double[:, ::1] _c
    cdef double* buf  # zeros and unit (m each), blocks (29 n)
    cdef double* zeros
    cdef double* unit  # zeros but for the row the dense Jacobian is writing
    cdef double* blocks
    cdef readonly int n, nb, m, kd

    def __cinit__(self, const double[::1] target, const double[::1] weights, double rod_min,
                  double rod_max, const double[:, ::1] centers, const double[::1] radii):
        cdef int i
        _model(&self.M, weights, rod_min, rod_max, centers, radii)
        _check("target", target.shape[0], 3)
        self._w, self._c, self._R = weights, centers, radii
        self.n, self.nb = self.M.n, self.M.nb
        self.m = self.n + 1 + self.n * self.nb
        self.kd = 8 if self.n > 2 else (5 if self.n > 1 else 2)
        self.buf = <double*>malloc((2 * self.m + 29 * self.n) * sizeof(double))
        if self.buf == NULL:
            raise MemoryError()
        self.zeros, self.unit, self.blocks = self.buf, self.buf + self.m, self.buf + 2 * self.m
        for i in range(2 * self.m):
            self.buf[i] = 0.0
        for i in range(3):
            self.t[i] = target[i]

    def __dealloc__(self):
        free(self.buf)

    cdef int _x(self, const double[:, ::1] x, str name="x") except -1:
        _check(name + " (nodes)", x.shape[0], self.n)
        _check(name + " (columns)", x.shape[1], 3)
        return 0

    def objective(self, const double[:, ::1] x):
        """``f(x)`` at nodes ``x`` (n, 3) (length unit squared)."""
        self._x(x)
        return _objective(&self.M, &x[0, 0], self.t)

    def constraints(self, const double[:, ::1] x, double[::1] g):
        """``g(x)`` into ``g`` (m,), feasible where every row is >= 0."""
        self._x(x)
        _check("g (rows)", g.shape[0], self.m)
        _constraints(&self.M, &x[0, 0], &g[0])

    def lagrangian_gradient(self, const double[:, ::1] x, const double[::1] lam,
                            double[:, ::1] out):
        """``grad f - J^T lam`` into ``out`` (n, 3); ``lam`` (m,), or None for ``grad f``."""
        self._x(x)
        self._x(out, "out")
        cdef const double* z = self.zeros
        if lam is not None:
            _check("lam (rows)", lam.shape[0], self.m)
            z = &lam[0]
        _lagrangian_gradient(&self.M, &x[0, 0], z, self.t, True, &out[0, 0])

    def jac_dot(self, const double[:, ::1] x, const double[:, ::1] dx, double[::1] out):
        """``J dx`` into ``out`` (m,), for a step ``dx`` (n, 3) at nodes ``x``."""
        self._x(x)
        self._x(dx, "dx")
        _check("out (rows)", out.shape[0], self.m)
        _jac_dot(&self.M, &x[0, 0], &dx[0, 0], &out[0])

    def jac_t_dot(self, const double[:, ::1] x, const double[::1] v, double[:, ::1] out):
        """``J^T v`` into ``out`` (n, 3), for ``v`` (m,) at nodes ``x``."""
        self._x(x)
        self._x(out, "out")
        _check("v (rows)", v.shape[0], self.m)
        _jac_t_dot(&self.M, &x[0, 0], &v[0], &out[0, 0])

    def jacobian(self, const double[:, ::1] x, double[:, ::1] out):
        """The dense Jacobian ``dg/dx`` into ``out`` (m, 3n): ``J^T e_j``, row by row."""
        self._x(x)
        _check("out (rows)", out.shape[0], self.m)
        _check("out (columns)", out.shape[1], 3 * self.n)
        cdef int j
        for j in range(self.m):
            self.unit[j] = 1.0
            _jac_t_dot(&self.M, &x[0, 0], self.unit, &out[j, 0])
            self.unit[j] = 0.0

    def tridiagonal(self, const double[:, ::1] lam, bint objective, double[:, ::1] w,
                    double[:, ::1] d):
        """The Hessians as ``2 (M kron I_3)``, ``M`` tridiagonal, for ``K`` multiplier vectors.

        ``M = e_n e_n^T + A^T diag(w) A - diag(mu)``, ``w = k - C^T lam_rod`` and
        ``mu`` the sum of each node's sphere multipliers: its diagonal ``d``, its
        off-diagonal ``-w[1:]``. ``objective=False``: the Hessian of ``-lam^T g``
        alone (``w = -C^T lam_rod``, no ``e_n e_n^T``).

        Parameters
        ----------
        lam : array, shape (K, m)
        objective : bool
        w, d : array, shape (K, n)
            Output.
        """
        cdef Py_ssize_t q, K = lam.shape[0]
        _check("lam (columns)", lam.shape[1], self.m)
        for name, arr in (("w", w), ("d", d)):
            _check(name + " (rows)", arr.shape[0], K)
            _check(name + " (columns)", arr.shape[1], self.n)
        for q in range(K):
            _tridiagonal(&self.M, &lam[q, 0], objective, &w[q, 0], &d[q, 0])

    def newton_factor(self, const double[:, ::1] x, const double[::1] lam,
                      const double[::1] sig, double delta, double[:, ::1] F):
        """Banded Cholesky of ``W(lam) + J^T diag(sig) J + delta I`` (3n x 3n) into ``F``.

        The interior point's condensed Newton matrix: ``W`` the Lagrangian's
        Hessian, ``J`` the Jacobian at ``x``. A symmetric band matrix of
        half-bandwidth ``kd`` (8 for n > 2), factored by LAPACK's ``dpbtrf``
        (lower), ``F`` (3n, kd + 1) its band storage (LAPACK's, column-major).

        Returns
        -------
        bool
            False if the matrix is not positive definite (``F`` is then undefined).
        """
        self._x(x)
        _check("lam (rows)", lam.shape[0], self.m)
        _check("sig (rows)", sig.shape[0], self.m)
        _check("F (rows)", F.shape[0], 3 * self.n)
        _check("F (columns)", F.shape[1], self.kd + 1)
        cdef int N = 3 * self.n, kd = self.kd, ldab = self.kd + 1, info = 0
        cdef char uplo = b"L"
        _newton_band(&self.M, &x[0, 0], &lam[0], &sig[0], delta, self.blocks, kd, &F[0, 0])
        dpbtrf(&uplo, &N, &kd, &F[0, 0], &ldab, &info)
        return info == 0

    def newton_solve(self, const double[:, ::1] F, double[:, ::1] rhs):
        """Solve with a factor of :meth:`newton_factor`, in place on ``rhs`` (n, 3)."""
        self._x(rhs, "rhs")
        _check("F (rows)", F.shape[0], 3 * self.n)
        _check("F (columns)", F.shape[1], self.kd + 1)
        cdef int N = 3 * self.n, kd = self.kd, ldab = self.kd + 1, one = 1, info = 0
        cdef char uplo = b"L"
        dpbtrs(&uplo, &N, &kd, &one, <double*>&F[0, 0], &ldab, &rhs[0, 0], &N, &info)


cdef void _jac_dot(const Model* M, const double* x, const double* dx, double* out) noexcept nogil:
    """``J dx`` (m,): ``dl_i = 2 D_i . dD_i`` through the rod rows, ``2 (O_i - c_b) . dO_i``."""
    cdef int n = M.n, i, b
    cdef double dl, prev = 0.0
    cdef double d[3]
    cdef double dd[3]
    cdef double e[3]
    for i in range(n):
        _rod(x, i, d)
        _rod(dx, i, dd)
        dl = 2.0 * (d[0] * dd[0] + d[1] * dd[1] + d[2] * dd[2])
        out[1 + i] = dl if i == 0 else dl - prev
        prev = dl
    out[0] = -prev
    for b in range(M.nb):
        for i in range(n):
            _sphere_row(M, x, b, i, e)
            out[n + 1 + b * n + i] = 2.0 * (e[0] * dx[3 * i] + e[1] * dx[3 * i + 1]
                                            + e[2] * dx[3 * i + 2])


cdef void _jac_t_dot(const Model* M, const double* x, const double* v, double* out) noexcept nogil:
    """``J^T v`` (n, 3): minus :func:`_lagrangian_gradient` without the objective."""
    _lagrangian_gradient(M, x, v, NULL, False, out)
    cdef int i
    for i in range(3 * M.n):
        out[i] = -out[i]


cdef void _tridiagonal(const Model* M, const double* lam, bint objective, double* w,
                       double* d) noexcept nogil:
    """``w`` (n,) and ``d`` (n,) of :meth:`Problem17.tridiagonal` for one multiplier vector."""
    cdef int n = M.n, i, b
    cdef double mu
    for i in range(n):
        w[i] = (M.w[i] if objective else 0.0) + _rod_multiplier(lam, n, i)
    for i in range(n):
        d[i] = w[i] + w[i + 1] if i < n - 1 else w[i]
    if objective:
        d[n - 1] += 1.0
    for i in range(n):
        if M.nb:
            mu = lam[n + 1 + i]
            for b in range(1, M.nb):
                mu += lam[n + 1 + b * n + i]
            d[i] -= mu


cdef void _newton_band(const Model* M, const double* x, const double* lam, const double* sig,
                       double delta, double* blocks, int kd, double* F) noexcept nogil:
    """``W(lam) + J^T diag(sig) J + delta I`` into the lower band storage ``F`` (3n, kd + 1).

    ``J^T diag(sig) J`` row by row: a rod row touches at most three consecutive
    nodes (its gradient blocks ``v``, the ``2 D`` of :func:`_jac_dot`), an obstacle
    row one node, so the sum is block-pentadiagonal with 3x3 blocks, collected in
    ``blocks`` (29 n): the diagonal blocks (n, 3, 3), the blocks ``(p, p-1)`` and
    ``(p, p-2)``, then ``W``'s tridiagonal (:func:`_tridiagonal`).
    """
    cdef int n = M.n, N = 3 * M.n, i, p, a, c, b, r, col
    cdef double* Hd = blocks
    cdef double* H1 = blocks + 9 * n
    cdef double* H2 = blocks + 18 * n
    cdef double* w = blocks + 27 * n
    cdef double* dg = blocks + 28 * n
    cdef double v[9]  # gradient blocks of one rod row at nodes i - 1, i, i + 1
    cdef double s
    for i in range(27 * n):
        blocks[i] = 0.0
    for i in range(n - 1):  # ordering row 2 + i: v0 = 2 D_i, v1 = -(v0 + v2), v2 = 2 D_{i+1}
        _rod(x, i, v)
        _rod(x, i + 1, v + 6)
        for a in range(3):
            v[a] *= 2.0
            v[6 + a] *= 2.0
            v[3 + a] = -(v[a] + v[6 + a])
        s = sig[2 + i]
        for a in range(3):
            for c in range(3):
                Hd[9 * i + 3 * a + c] += s * (v[3 + a] * v[3 + c])
                Hd[9 * (i + 1) + 3 * a + c] += s * (v[6 + a] * v[6 + c])
                H1[9 * (i + 1) + 3 * a + c] += s * (v[6 + a] * v[3 + c])
                if i > 0:
                    Hd[9 * (i - 1) + 3 * a + c] += s * (v[a] * v[c])
                    H1[9 * i + 3 * a + c] += s * (v[3 + a] * v[c])
                    H2[9 * (i + 1) + 3 * a + c] += s * (v[6 + a] * v[c])
    _rod(x, n - 1, v)  # row 0 (rod_max): -2 D_n at node n - 1, +2 D_n at node n - 2
    _rod(x, 0, v + 3)  # row 1 (rod_min): 2 D_1 at node 0
    for a in range(3):
        for c in range(3):
            s = 4.0 * (v[a] * v[c])
            Hd[9 * (n - 1) + 3 * a + c] += sig[0] * s
            if n > 1:
                Hd[9 * (n - 2) + 3 * a + c] += sig[0] * s
                H1[9 * (n - 1) + 3 * a + c] -= sig[0] * s
            Hd[3 * a + c] += sig[1] * (4.0 * (v[3 + a] * v[3 + c]))
    for i in range(n):  # obstacle rows: 4 sig (O_i - c_b)(O_i - c_b)^T on node i
        for b in range(M.nb):
            _sphere_row(M, x, b, i, v)
            s = 4.0 * sig[n + 1 + b * n + i]
            for a in range(3):
                for c in range(3):
                    Hd[9 * i + 3 * a + c] += s * (v[a] * v[c])
    _tridiagonal(M, lam, True, w, dg)  # W = 2 (M kron I_3), and delta, on the diagonals
    for i in range(n):
        for a in range(3):
            Hd[9 * i + 4 * a] += 2.0 * dg[i] + delta
            if i > 0:
                H1[9 * i + 4 * a] -= 2.0 * w[i]
    for i in range(N * (kd + 1)):  # LAPACK's lower band storage: A[r, col] at F[col, r - col]
        F[i] = 0.0
    for p in range(n):
        for a in range(3):
            r = 3 * p + a
            for c in range(3):
                if c <= a:
                    F[(3 * p + c) * (kd + 1) + a - c] = Hd[9 * p + 3 * a + c]
                if p > 0:
                    col = 3 * (p - 1) + c
                    F[col * (kd + 1) + r - col] = H1[9 * p + 3 * a + c]
                if p > 1:
                    col = 3 * (p - 2) + c
                    F[col * (kd + 1) + r - col] = H2[9 * p + 3 * a + c]


# ---------------------------------------------------------------- closed form
cdef bint _equal_weight(const Model* M, const double* t, double* x, double* lam) noexcept nogil:
    """The equal-weight optimum without obstacles into ``x`` (n, 3), ``lam`` (m,); False if none."""
    cdef int n = M.n, m = M.n + 1 + M.n * M.nb, i
    cdef double k0 = M.w[0]
    if not k0 > 0:
        return False
    for i in range(1, n):
        if M.w[i] != k0:
            return False
    cdef double dist = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
    if not dist > 0:
        return False
    for i in range(n + 1, m):
        lam[i] = 0.0
    if n > 1 and dist < n * M.rod_min:
        _folded_chain(n, t, dist, M.rod_min, k0, x, lam)
        return True
    cdef double L = dist / (n + k0)
    L = M.rod_min if L < M.rod_min else L
    L = M.rod_max if L > M.rod_max else L
    cdef double c = k0 - (dist - n * L) / L, s
    cdef double ux = t[0] / dist, uy = t[1] / dist, uz = t[2] / dist
    for i in range(n):
        s = L * (i + 1.0)
        x[3 * i] = s * ux; x[3 * i + 1] = s * uy; x[3 * i + 2] = s * uz
    cdef double mu = n * c if c > 0 else 0.0
    lam[0] = mu - n * c
    lam[1] = mu
    for i in range(1, n):
        lam[1 + i] = mu - c * i
    return True


cdef void _folded_chain(int n, const double* t, double dist, double rod_min, double k0,
                        double* x, double* lam) noexcept nogil:
    """The folded chain (``0 < |S_t| < n rod_min``) into ``x`` (n, 3) and ``lam[:n + 1]``."""
    cdef double ux = t[0] / dist, uy = t[1] / dist, uz = t[2] / dist
    cdef double a = dist / n
    cdef double hh = rod_min * rod_min - a * a
    cdef double h = sqrt(hh if hh > 0 else 0.0)
    cdef double w0, w1, w2
    if fabs(uz) < 0.9:  # helper (0, 0, 1): v1 = u x helper / |.|, v2 = u x v1
        w0 = uy; w1 = -ux; w2 = 0.0
    else:  # helper (1, 0, 0)
        w0 = 0.0; w1 = uz; w2 = -uy
    cdef double norm = sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    cdef double v10 = w0 / norm, v11 = w1 / norm, v12 = w2 / norm
    cdef double v20 = uy * v12 - uz * v11, v21 = uz * v10 - ux * v12, v22 = ux * v11 - uy * v10
    cdef double px = 0.0, py = 0.0, pz = 0.0, ang, ca, sa
    cdef int i
    for i in range(n):
        ang = 2.0 * PI * (i + 1) / n
        ca = cos(ang); sa = sin(ang)
        px += a * ux + h * (ca * v10 + sa * v20)
        py += a * uy + h * (ca * v11 + sa * v21)
        pz += a * uz + h * (ca * v12 + sa * v22)
        x[3 * i] = px; x[3 * i + 1] = py; x[3 * i + 2] = pz
    x[3 * n - 3] = t[0]; x[3 * n - 2] = t[1]; x[3 * n - 1] = t[2]  # exact, not rounded
    lam[0] = 0.0
    lam[1] = n * k0
    for i in range(1, n):
        lam[1 + i] = k0 * (n - i)


def equal_weight_closed_form(const double[::1] target, const double[::1] weights, double rod_min,
                             double rod_max, double[:, ::1] x, double[::1] lam):
    """The equal-weight optimum of problem (17) without obstacles, written in place.

    Applies when every weight equals ``k > 0`` and ``S_t != 0``: the straight
    chain ``O_i = i L u`` or, where ``|S_t| < n rod_min`` (n >= 2), the folded
    chain (module docstring), with the rod rows' explicit multipliers and
    zeros on the obstacle rows.

    Parameters
    ----------
    target : array, shape (3,)
    weights : array, shape (n,)
    rod_min, rod_max : float
    x : array, shape (n, 3)
        Output: the nodes (length unit).
    lam : array, shape (m,)
        Output: the multipliers; ``m - n - 1`` obstacle rows, any count.

    Returns
    -------
    bool
        Whether it applies (``x`` and ``lam`` untouched if not).
    """
    cdef Model M
    M.n = <int>weights.shape[0]
    M.nb = 0
    if M.n < 1:
        raise ValueError("weights: expected at least one node, got 0")
    _check("x (nodes)", x.shape[0], M.n)
    _check("x (columns)", x.shape[1], 3)
    _check("target", target.shape[0], 3)
    if lam.shape[0] < M.n + 1 or (lam.shape[0] - M.n - 1) % M.n:
        raise ValueError(f"lam: expected n + 1 + n nb rows, got {lam.shape[0]}")
    M.nb = <int>((lam.shape[0] - M.n - 1) // M.n)
    M.w = &weights[0]
    M.rod_min = rod_min
    M.rod_max = rod_max
    cdef bint ok
    with nogil:
        ok = _equal_weight(&M, &target[0], &x[0, 0], &lam[0])
    return bool(ok)


def closed_form_certificate(const double[::1] target, const double[::1] weights, double rod_min,
                            double rod_max, const double[:, ::1] centers,
                            const double[::1] radii, double[:, ::1] x, double[::1] lam):
    """:func:`equal_weight_closed_form` and, where it applies, its :func:`kkt_certificate`.

    Parameters
    ----------
    target, weights, rod_min, rod_max, centers, radii
        As for :func:`kkt_certificate`.
    x : array, shape (n, 3)
        Output: the closed-form nodes.
    lam : array, shape (m,)
        Output: their multipliers.

    Returns
    -------
    (applies, stationarity, complementarity, dual_infeasibility, primal_infeasibility, objective)
        The five numbers are NaN when the closed form does not apply.
    """
    cdef Model M
    cdef double out[5]
    cdef double stack[STACK_WORK]
    cdef bint ok
    _model(&M, weights, rod_min, rod_max, centers, radii)
    _check_point(&M, x, lam, target)
    cdef double* work = _work_array(&M, stack)
    with nogil:
        ok = _equal_weight(&M, &target[0], &x[0, 0], &lam[0])
        if ok:
            _kkt(&M, &x[0, 0], &lam[0], &target[0], work, out)
    if work != stack:
        free(work)
    if not ok:
        return False, NAN, NAN, NAN, NAN, NAN
    return True, out[0], out[1], out[2], out[3], out[4]


def batch_closed_form_certificate(const double[:, ::1] targets, const double[::1] weights,
                                  double rod_min, double rod_max, const double[:, ::1] centers,
                                  const double[::1] radii, double kkt_tol, double feas_tol,
                                  double[:, :, ::1] x, double[:, ::1] lam, double[::1] f,
                                  double[::1] kkt, double[::1] viol, unsigned char[::1] ok):
    """:func:`closed_form_certificate` for ``K`` targets, and the certificate's verdict.

    Parameters
    ----------
    targets : array, shape (K, 3)
    weights, rod_min, rod_max, centers, radii
        As for :func:`kkt_certificate`.
    kkt_tol, feas_tol : float
        The solver's ``kkt_tol`` and ``FEASIBILITY_TOL``.
    x : array, shape (K, n, 3)
        Output: the closed-form nodes of each target.
    lam : array, shape (K, m)
        Output: their multipliers.
    f, kkt, viol : array, shape (K,)
        Output: objective, KKT residual (the largest part) and largest violation.
    ok : array of uint8, shape (K,)
        Output: 1 where the closed form applies and its certificate holds (as
        ``solve_paper_fast`` tests it), else 0. Rows where it does not apply
        are left as they were; rows where it applies but is not certified are written.

    Returns
    -------
    int
        The number of certified targets.
    """
    cdef Model M
    cdef double out[5]
    cdef Py_ssize_t K = targets.shape[0], q, count = 0
    _model(&M, weights, rod_min, rod_max, centers, radii)
    _check("targets (columns)", targets.shape[1], 3)
    for name, got in (("x", x.shape[0]), ("lam", lam.shape[0]), ("f", f.shape[0]),
                      ("kkt", kkt.shape[0]), ("viol", viol.shape[0]), ("ok", ok.shape[0])):
        _check(name + " (targets)", got, K)
    _check("x (nodes)", x.shape[1], M.n)
    _check("x (columns)", x.shape[2], 3)
    _check("lam (rows)", lam.shape[1], M.n + 1 + M.n * M.nb)
    if K == 0:
        return 0
    cdef double stack[STACK_WORK]
    cdef double* work = _work_array(&M, stack)
    with nogil:
        for q in range(K):
            ok[q] = 0
            if not _equal_weight(&M, &targets[q, 0], &x[q, 0, 0], &lam[q, 0]):
                continue
            _kkt(&M, &x[q, 0, 0], &lam[q, 0], &targets[q, 0], work, out)
            if _is_certified(out, kkt_tol, rod_max, feas_tol):
                ok[q] = 1
                count += 1
            f[q] = out[4]
            kkt[q] = _nanmax(_nanmax(_nanmax(out[0], out[1]), out[2]), out[3])
            viol[q] = out[3]
    if work != stack:
        free(work)
    return count


# ---------------------------------------------------------------- single contact
cdef double _straight_length(const Model* M, const double* t) noexcept nogil:
    """Rod length ``|S_t| / (n + k)`` of the straight optimum, or 0 if there is no candidate.

    None for unequal weights, ``S_t = 0``, or a rod bound active in the straight optimum.
    """
    cdef int i
    cdef double k = M.w[0]
    if not k > 0:
        return 0.0
    for i in range(1, M.n):
        if M.w[i] != k:
            return 0.0
    cdef double dist = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
    if dist == 0.0:
        return 0.0
    cdef double L = dist / (M.n + k)
    return L if M.rod_min < L < M.rod_max else 0.0


cdef bint _candidate(const Model* M, const double* t, double L, int b, int j0, double* x,
                     double* lam) noexcept nogil:
    """The candidate with node ``j0`` (0-based) on sphere ``b``; writes ``x``, ``lam``.

    It exists when that node of the straight optimum (rods of length ``L``)
    is inside the sphere and :func:`_contact_candidate` accepts it.
    """
    cdef double dist = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
    cdef double s = (j0 + 1.0) * L
    cdef double qx = s * (t[0] / dist) - M.c[3 * b]
    cdef double qy = s * (t[1] / dist) - M.c[3 * b + 1]
    cdef double qz = s * (t[2] / dist) - M.c[3 * b + 2]
    if not qx * qx + qy * qy + qz * qz < M.R[b] * M.R[b]:
        return False
    return _contact_candidate(M, t, b, j0 + 1, qx, qy, qz, x, lam)


cdef inline void _zero(double* v, int count) noexcept nogil:
    cdef int i
    for i in range(count):
        v[i] = 0.0


cdef bint _contact_candidate(const Model* M, const double* t, int b, int j, double qx, double qy,
                             double qz, double* x, double* lam) noexcept nogil:
    """Node ``j`` (1-based) on sphere ``b`` nearest to ``Q = c + q``; writes ``x``, ``lam``.

    Free rods in closed form, pooled rods by :func:`_pooled_contact`. Returns
    whether the candidate exists (its rods within the bounds, Newton converged).
    """
    cdef int n = M.n, m = n - j, i
    cdef double k = M.w[0]
    cdef double cx = M.c[3 * b], cy = M.c[3 * b + 1], cz = M.c[3 * b + 2], R = M.R[b]
    cdef double qn = sqrt(qx * qx + qy * qy + qz * qz)
    if qn < 1e-12 * R:
        return False  # Q at the centre: every side is equal; left to the local solver
    cdef double scale = R / qn
    cdef double px = cx + scale * qx, py = cy + scale * qy, pz = cz + scale * qz
    cdef double a = sqrt(px * px + py * py + pz * pz) / j
    cdef double ex = t[0] - px, ey = t[1] - py, ez = t[2] - pz
    cdef double d = sqrt(ex * ex + ey * ey + ez * ez)
    cdef double bl = d / (m + k), s, tt, gx, gy, gz, mu
    if m and bl < a:  # the ordering row between the groups binds: pooled rods
        return _pooled_contact(M, t, b, j, px, py, pz, x, lam)
    if not (M.rod_min <= a <= M.rod_max and (m == 0 or a <= bl <= M.rod_max)):
        return False  # (a >= rod_min > 0 from here on)
    for i in range(j):
        tt = (i + 1.0) / j
        x[3 * i] = tt * px; x[3 * i + 1] = tt * py; x[3 * i + 2] = tt * pz
    s = 2.0 * k * a  # d/dO_j of k ls_j^2
    gx = s * (px / (a * j)); gy = s * (py / (a * j)); gz = s * (pz / (a * j))
    if m:
        ex = ex / d; ey = ey / d; ez = ez / d
        for i in range(m):
            tt = (i + 1.0) * bl
            x[3 * (j + i)] = px + tt * ex
            x[3 * (j + i) + 1] = py + tt * ey
            x[3 * (j + i) + 2] = pz + tt * ez
        s = 2.0 * k * bl  # d/dO_j of k ls_{j+1}^2
        gx -= s * ex; gy -= s * ey; gz -= s * ez
    else:
        x[3 * n - 3] = px; x[3 * n - 2] = py; x[3 * n - 1] = pz
        gx -= 2.0 * ex; gy -= 2.0 * ey; gz -= 2.0 * ez
    _zero(lam, n + 1 + n * M.nb)
    # stationarity at O_j: grad f = mu * 2 (P - c)
    mu = gx * (px - cx) + gy * (py - cy) + gz * (pz - cz)
    lam[n + 1 + b * n + j - 1] = mu / (2.0 * R * R)
    return True


cdef bint _pooled_contact(const Model* M, const double* t, int b, int j, double px, double py,
                          double pz, double* x, double* lam) noexcept nogil:
    """Every rod of length ``a = |P| / j``: Newton on the Lagrange system of ``F`` from ``P``.

    Writes ``x``, ``lam`` and returns True for a converged minimum
    (tangent-plane Hessian > 0) whose rods are within the bounds. Where a
    division by zero would occur (``P`` at the base or at the target, rods
    parallel to the contact normal) there is no candidate.
    """
    cdef int n = M.n, it, r
    cdef double k = M.w[0]
    cdef double cx = M.c[3 * b], cy = M.c[3 * b + 1], cz = M.c[3 * b + 2], R = M.R[b]
    cdef double grad[3]
    cdef double hess[9]
    cdef double jac[16]
    cdef double step[4]
    cdef double nu = 0.0, wx, wy, wz, pn, ex, ey, ez, d, a
    for it in range(31):
        if it == 30:
            return False  # no convergence
        if not _pooled_derivatives(t, px, py, pz, k, n, j, grad, hess):
            return False
        wx = px - cx; wy = py - cy; wz = pz - cz
        if it == 0:
            nu = (grad[0] * wx + grad[1] * wy + grad[2] * wz) / (2.0 * R * R)
        _lagrange_system(grad, hess, nu, wx, wy, wz, R, jac, step)
        if not _solve4(jac, step):
            return False
        pn = sqrt(px * px + py * py + pz * pz)
        px += step[0]; py += step[1]; pz += step[2]; nu += step[3]
        if fabs(step[0]) <= 1e-13 * pn and fabs(step[1]) <= 1e-13 * pn and \
                fabs(step[2]) <= 1e-13 * pn:
            break  # quadratic convergence: one step past this
    wx = px - cx; wy = py - cy; wz = pz - cz
    ex = t[0] - px; ey = t[1] - py; ez = t[2] - pz
    d = sqrt(ex * ex + ey * ey + ez * ez)
    a = sqrt(px * px + py * py + pz * pz) / j
    if not (M.rod_min <= a <= M.rod_max) or d < (n - j) * a:
        return False
    for r in range(3):  # the Lagrangian's Hessian, at the last Newton point
        hess[4 * r] -= 2.0 * nu
    if not _tangent_min_eig(hess, wx, wy, wz) > 0:
        return False  # a saddle of F on the sphere, not a minimum
    _pooled_chain(n, px, py, pz, a, j, ex / d, ey / d, ez / d, x)
    _zero(lam, n + 1 + n * M.nb)
    return _pooled_multipliers(n, t, x, px, py, pz, wx, wy, wz, a, j, k, b, lam)


cdef bint _pooled_derivatives(const double* t, double px, double py, double pz, double k, int n,
                              int j, double* grad, double* hess) noexcept nogil:
    """Gradient (3,) and Hessian (3, 3) of the pooled ``F(P)``; False for ``P`` at 0 or ``S_t``."""
    cdef int m = n - j, r, q
    cdef double pn = sqrt(px * px + py * py + pz * pz)
    cdef double ex = t[0] - px, ey = t[1] - py, ez = t[2] - pz
    cdef double d = sqrt(ex * ex + ey * ey + ez * ez)
    if pn == 0.0 or d == 0.0:
        return False
    cdef double ph[3]
    cdef double eh[3]
    cdef double ga[3]
    cdef double v[3]
    ph[0] = px / pn; ph[1] = py / pn; ph[2] = pz / pn
    eh[0] = ex / d; eh[1] = ey / d; eh[2] = ez / d
    cdef double a = pn / j
    cdef double tt = d - m * a, eye, haa, hdd
    for r in range(3):
        ga[r] = ph[r] / j
        v[r] = -eh[r] - m * ga[r]
    for r in range(3):
        grad[r] = 2.0 * k * n * a * ga[r] + 2.0 * tt * v[r]
        for q in range(3):
            eye = 1.0 if r == q else 0.0
            haa = (eye - ph[r] * ph[q]) / (j * pn)
            hdd = (eye - eh[r] * eh[q]) / d
            hess[3 * r + q] = (2.0 * k * n * (ga[r] * ga[q] + a * haa) + 2.0 * v[r] * v[q]
                               + 2.0 * tt * (hdd - m * haa))
    return True


cdef void _lagrange_system(const double* grad, const double* hess, double nu, double wx,
                           double wy, double wz, double R, double* jac,
                           double* rhs) noexcept nogil:
    """Newton system of ``grad F = 2 nu w``, ``|w|^2 = R^2`` (``w = P - c``): ``jac`` (4, 4), ``rhs``."""
    cdef double w[3]
    cdef int r, q
    w[0] = wx; w[1] = wy; w[2] = wz
    for r in range(3):
        for q in range(3):
            jac[4 * r + q] = hess[3 * r + q] - (2.0 * nu if r == q else 0.0)
        jac[4 * r + 3] = -2.0 * w[r]
        jac[12 + r] = 2.0 * w[r]
        rhs[r] = -(grad[r] - 2.0 * nu * w[r])
    jac[15] = 0.0
    rhs[3] = -(wx * wx + wy * wy + wz * wz - R * R)


cdef bint _solve4(double* A, double* rhs) noexcept nogil:
    """Solve ``A y = rhs`` in place (``rhs`` becomes ``y``), ``A`` (4, 4) overwritten.

    Gaussian elimination with partial pivoting; False for an exactly singular
    ``A`` (a zero pivot, as LAPACK's ``gesv`` reports it).
    """
    cdef int col, r, q, piv
    cdef double tmp, fac, acc
    for col in range(4):
        piv = col
        for r in range(col + 1, 4):
            if fabs(A[4 * r + col]) > fabs(A[4 * piv + col]):
                piv = r
        if A[4 * piv + col] == 0.0:
            return False
        if piv != col:
            for q in range(4):
                tmp = A[4 * col + q]; A[4 * col + q] = A[4 * piv + q]; A[4 * piv + q] = tmp
            tmp = rhs[col]; rhs[col] = rhs[piv]; rhs[piv] = tmp
        for r in range(col + 1, 4):
            fac = A[4 * r + col] / A[4 * col + col]
            for q in range(col, 4):
                A[4 * r + q] -= fac * A[4 * col + q]
            rhs[r] -= fac * rhs[col]
    for r in range(3, -1, -1):
        acc = rhs[r]
        for q in range(r + 1, 4):
            acc -= A[4 * r + q] * rhs[q]
        rhs[r] = acc / A[4 * r + r]
    return True


cdef double _tangent_min_eig(const double* H, double wx, double wy, double wz) noexcept nogil:
    """Smallest eigenvalue of symmetric ``H`` (3, 3) on the plane normal to ``w`` (NaN if w = 0)."""
    cdef double wn = sqrt(wx * wx + wy * wy + wz * wz)
    if wn == 0.0:
        return NAN
    cdef double ux = wx / wn, uy = wy / wn, uz = wz / wn, ax, ay, az
    if fabs(uz) < 0.9:  # t1 = u x e_z
        ax = uy; ay = -ux; az = 0.0
    else:  # t1 = u x e_x
        ax = 0.0; ay = uz; az = -uy
    cdef double an = sqrt(ax * ax + ay * ay + az * az)
    cdef double t1[3]
    cdef double t2[3]
    t1[0] = ax / an; t1[1] = ay / an; t1[2] = az / an
    t2[0] = uy * t1[2] - uz * t1[1]
    t2[1] = uz * t1[0] - ux * t1[2]
    t2[2] = ux * t1[1] - uy * t1[0]
    cdef double m00 = 0.0, m11 = 0.0, m01 = 0.0, half
    cdef int r, q
    for r in range(3):
        for q in range(3):
            m00 += t1[r] * H[3 * r + q] * t1[q]
            m11 += t2[r] * H[3 * r + q] * t2[q]
            m01 += t1[r] * H[3 * r + q] * t2[q]
    half = 0.5 * (m00 - m11)
    return 0.5 * (m00 + m11) - sqrt(half * half + m01 * m01)


cdef void _pooled_chain(int n, double px, double py, double pz, double a, int j, double ux,
                        double uy, double uz, double* x) noexcept nogil:
    """Nodes of the pooled contact: ``j`` rods to ``P``, then rods of length ``a`` along ``u``."""
    cdef int i
    cdef double tt
    for i in range(j):
        tt = (i + 1.0) / j
        x[3 * i] = tt * px; x[3 * i + 1] = tt * py; x[3 * i + 2] = tt * pz
    for i in range(n - j):
        tt = (i + 1.0) * a
        x[3 * (j + i)] = px + tt * ux
        x[3 * (j + i) + 1] = py + tt * uy
        x[3 * (j + i) + 2] = pz + tt * uz


cdef bint _pooled_multipliers(int n, const double* t, const double* x, double px, double py,
                              double pz, double wx, double wy, double wz, double a, int j,
                              double k, int b, double* lam) noexcept nogil:
    """Multipliers of the pooled contact into ``lam`` (rod rows and sphere ``b``'s row).

    The sphere's ``mu`` makes the rods before the contact parallel to their
    force; the rod rows follow as in ``vgt.planning.paper.fast.rod_multipliers``.
    False (no candidate) when ``w = P - c`` is parallel to ``P``.
    """
    cdef double rx = t[0] - x[3 * n - 3], ry = t[1] - x[3 * n - 2], rz = t[2] - x[3 * n - 1]
    cdef double hx = px / (a * j), hy = py / (a * j), hz = pz / (a * j)
    cdef double cwx = wy * hz - wz * hy, cwy = wz * hx - wx * hz, cwz = wx * hy - wy * hx
    cdef double crx = ry * hz - rz * hy, cry = rz * hx - rx * hz, crz = rx * hy - ry * hx
    cdef double ww = cwx * cwx + cwy * cwy + cwz * cwz
    if ww == 0.0:
        return False
    cdef double mu = -(crx * cwx + cry * cwy + crz * cwz) / ww
    cdef double cum = 0.0, top = 0.0, dx, dy, dz, fx, fy, fz
    cdef int i
    # first pass: the running sums into lam[2 + i] (i < n - 1), the last one kept in cum
    for i in range(n):
        dx = x[3 * i]; dy = x[3 * i + 1]; dz = x[3 * i + 2]
        if i > 0:
            dx -= x[3 * i - 3]; dy -= x[3 * i - 2]; dz -= x[3 * i - 1]
        if i < j:
            fx = rx + mu * wx; fy = ry + mu * wy; fz = rz + mu * wz
        else:
            fx = rx; fy = ry; fz = rz
        cum += k - (fx * dx + fy * dy + fz * dz) / (dx * dx + dy * dy + dz * dz)
        if i < n - 1:
            lam[2 + i] = cum
        top = _nanmax(top, cum)
    lam[0] = top - cum
    lam[1] = top
    for i in range(n - 1):
        lam[2 + i] = top - lam[2 + i]
    lam[n + 1 + b * n + j - 1] = mu
    return True


def single_contact_candidates(const double[::1] target, const double[::1] weights,
                              double rod_min, double rod_max, const double[:, ::1] centers,
                              const double[::1] radii, double[:, :, ::1] xs,
                              double[:, ::1] lams):
    """Every single-contact candidate: one per (sphere, straight-optimum node inside it).

    Parameters
    ----------
    target, weights, rod_min, rod_max, centers, radii
        As for :func:`kkt_certificate` (equal weights, else there is no candidate).
    xs : array, shape (nb n, n, 3)
        Output: the candidates' nodes, ``xs[:count]``, sphere by sphere, node by node.
    lams : array, shape (nb n, m)
        Output: their multipliers.

    Returns
    -------
    int
        ``count``, the number of candidates.
    """
    cdef Model M
    cdef int b, j0, count = 0
    cdef double L
    _model(&M, weights, rod_min, rod_max, centers, radii)
    _check("target", target.shape[0], 3)
    _check("xs (candidates)", xs.shape[0], M.nb * M.n)
    _check("lams (candidates)", lams.shape[0], M.nb * M.n)
    _check("xs (nodes)", xs.shape[1], M.n)
    _check("xs (columns)", xs.shape[2], 3)
    _check("lams (rows)", lams.shape[1], M.n + 1 + M.n * M.nb)
    if M.nb == 0:
        return 0
    with nogil:
        L = _straight_length(&M, &target[0])
        for b in range(M.nb if L > 0 else 0):
            for j0 in range(M.n):
                if _candidate(&M, &target[0], L, b, j0, &xs[count, 0, 0], &lams[count, 0]):
                    count += 1
    return count


def best_single_contact(const double[::1] target, const double[::1] weights, double rod_min,
                        double rod_max, const double[:, ::1] centers, const double[::1] radii,
                        double kkt_tol, double feas_tol, double[:, ::1] x_best,
                        double[::1] lam_best):
    """The certified :func:`single_contact_candidates` candidate of least objective.

    Parameters
    ----------
    target, weights, rod_min, rod_max, centers, radii
        As for :func:`kkt_certificate`.
    kkt_tol, feas_tol : float
        As for :func:`batch_closed_form_certificate`.
    x_best : array, shape (n, 3)
        Output: the best candidate's nodes (ties keep the first candidate).
    lam_best : array, shape (m,)
        Output: its multipliers.

    Returns
    -------
    (found, stationarity, complementarity, dual_infeasibility, primal_infeasibility, objective)
        The certificate of the best candidate (NaN when none is certified).
    """
    cdef Model M
    cdef double out[5]
    cdef double best[5]
    cdef int b, j0, i, m
    cdef bint found = False
    cdef double L
    _model(&M, weights, rod_min, rod_max, centers, radii)
    _check_point(&M, x_best, lam_best, target)
    m = M.n + 1 + M.n * M.nb
    best[0] = NAN; best[1] = NAN; best[2] = NAN; best[3] = NAN; best[4] = NAN
    if M.nb == 0:
        return False, NAN, NAN, NAN, NAN, NAN
    cdef double* x = <double*>malloc((3 * M.n + m + _kkt_work(&M)) * sizeof(double))
    if x == NULL:
        raise MemoryError()
    cdef double* lam = x + 3 * M.n
    cdef double* work = lam + m
    cdef double* xb = &x_best[0, 0]
    with nogil:
        L = _straight_length(&M, &target[0])
        for b in range(M.nb if L > 0 else 0):
            for j0 in range(M.n):
                if not _candidate(&M, &target[0], L, b, j0, x, lam):
                    continue
                _kkt(&M, x, lam, &target[0], work, out)
                if _is_certified(out, kkt_tol, rod_max, feas_tol) and (
                        not found or out[4] < best[4]):
                    found = True
                    for i in range(5):
                        best[i] = out[i]
                    for i in range(3 * M.n):
                        xb[i] = x[i]
                    for i in range(m):
                        lam_best[i] = lam[i]
    free(x)
    return bool(found), best[0], best[1], best[2], best[3], best[4]


# ---------------------------------------------------------------- ik and stroke
def chain_ik_stroke(const double[::1] p, const double[:, ::1] nodes, double act_min,
                    double act_max, double[:, ::1] act):
    """Actuator lengths of a chain from its nodes, and its smallest stroke margin.

    The frames and the one-module inverse of ``vgt.kernels.kinematics``
    (``chain_frames``, ``inverse``: the same cdef functions) module by
    module, stopping at the first unreachable one.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
        The packed geometry (``ModuleGeometry.packed``).
    nodes : array, shape (n, 3)
        World positions of ``O_1..O_n`` (length unit).
    act_min, act_max : float
        The stroke (length unit).
    act : array, shape (n, 3)
        Output: the actuator lengths (rows from an unreachable module on are undefined).

    Returns
    -------
    (code, module, tx, ty, tz, margin, mi, mk)
        ``code`` 0 when every module is reachable, else the reachability code
        (1 behind the base, ``2 + side`` no root) of module ``module``
        (0-based) whose local top centre is ``(tx, ty, tz)``; ``margin =
        min(l - act_min, act_max - l)`` over all actuators, first attained at
        module ``mi``, actuator ``mk`` (NaN, -1, -1 when unreachable).
    """
    cdef Py_ssize_t n = nodes.shape[0], i, kk
    cdef double rots[18]  # R_{i-1} and R_i, alternating
    cdef double top[3]
    cdef double cs[6]
    cdef const double* prev
    cdef const double* base
    cdef double* rot
    cdef int code = 0
    cdef Py_ssize_t bad = -1, wi = 0, wk = 0
    cdef double worst = INFINITY, v, mg
    _check_p(p)
    _check("nodes (columns)", nodes.shape[1], 3)
    _check("act (modules)", act.shape[0], n)
    _check("act (columns)", act.shape[1], 3)
    with nogil:
        for i in range(n):
            if i == 0:
                prev = &IDENTITY[0]
                base = &ORIGIN[0]
            else:
                prev = &rots[9 * ((i - 1) % 2)]
                base = &nodes[i - 1, 0]
            rot = &rots[9 * (i % 2)]
            _frame_step(prev, base, &nodes[i, 0], top, rot)
            code = _inverse_cs(&p[0], top, cs)
            if code:
                bad = i
                break
            _lengths_from_cs(&p[0], cs, &act[i, 0])
        if bad < 0:
            for i in range(n):
                for kk in range(3):
                    v = act[i, kk]
                    mg = v - act_min if v - act_min < act_max - v else act_max - v
                    if mg < worst:
                        worst = mg; wi = i; wk = kk
    if bad >= 0:
        return code, bad, top[0], top[1], top[2], NAN, -1, -1
    return 0, -1, 0.0, 0.0, 0.0, worst, wi, wk
