# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""The real-time servo's tick, compiled: its QP's data before the solve, the command after.

``vgt.motion.servo`` documents the method (the tip and normal tasks, the
bounds with braking room, the velocity dampers, the statuses); these are its
formulas, written once (:func:`screen_weights`: the self pairs' screen). :func:`tick_problem` fills the QP of one tick (Hessian,
gradient, the bounds of the step and the dampers' right-hand sides, in the
layout of DAQP: ``lower <= (x, rows x) <= upper``); :func:`tick_finish`
takes the solver's step (or brakes when there was none), clips it into the
bounds, writes the command and says what held it back; :func:`screen_distance`
says how far the next tick must measure pairs, :func:`rate_bound` bounds a
pair row's ``|g|_1``, :func:`braking_step` and :func:`braking_distance` are
the stroke's braking room, :func:`braking_share` the dampers' rate. Imports nothing from
``vgt``; inputs are C-contiguous float64 arrays, outputs arrays the caller
allocated.

The parameter vector ``par`` (``PAR_SIZE``):

``PAR_GAIN``, ``PAR_NORMAL_GAIN``
    Proportional gains per tick (``gain / rate``, at most 1).
``PAR_NORMAL_WEIGHT``
    ``w_n`` of the normal task (length units squared).
``PAR_DAMPING``
    ``lambda`` relative to the mean squared column norm of the tip Jacobian.
``PAR_XI``
    Damper rate near the required clearance (fraction of the gap per tick).
``PAR_MAX_STEP``, ``PAR_MAX_CHANGE``
    ``vmax / rate`` and ``amax / rate^2`` (length unit per tick, per tick^2).
``PAR_ROOM_FULL``
    ``B(vmax / rate)``: from farther than this an actuator at full speed can
    always stop before its stroke end.
``PAR_LO``, ``PAR_HI``
    The stroke.
``PAR_BATTEN``
    The batten (the screen's bound on the frame rates' lever).
"""

from libc.math cimport INFINITY, fabs, floor, fmax, fmin, sqrt
from libc.stdint cimport int64_t

PAR_GAIN = 0
PAR_NORMAL_GAIN = 1
PAR_NORMAL_WEIGHT = 2
PAR_DAMPING = 3
PAR_XI = 4
PAR_MAX_STEP = 5
PAR_MAX_CHANGE = 6
PAR_ROOM_FULL = 7
PAR_LO = 8
PAR_HI = 9
PAR_BATTEN = 10
PAR_SIZE = 11

#: :func:`tick_finish`: the step made its progress (or nothing held it back).
TICK_TRACKING = 0
#: A damper row held the step back (or the QP had no solution and the arm braked).
TICK_BLOCKED = 1
#: A stroke bound held it back.
TICK_LIMIT = 2
#: Only the acceleration bound held it back (speeding up or slowing down).
TICK_ACCELERATING = 3
#: Nothing held it back, yet no progress: the target is out of reach from here.
TICK_NO_PROGRESS = 4

#: The "no bound" of DAQP's upper bounds of the damper rows.
cdef double NO_BOUND = 1e30


cdef inline double _braking_step(double room, double a) nogil:
    """``S(D)``: the largest step after which the actuator stops within ``room``."""
    cdef double d = fmax(room, 0.0)
    cdef double k = floor(0.5 * (sqrt(1.0 + 8.0 * d / a) - 1.0))
    if a * k * (k + 1.0) / 2.0 > d:  # rounding of the root
        k -= 1.0
    if k < 0.0:
        k = 0.0
    return k * a + (d - a * k * (k + 1.0) / 2.0) / (k + 1.0)


cdef inline double _braking_share(double speed, double a, double xi) nogil:
    """``rho(S)``: the fraction of its gap a row may close per tick under the step bound ``S``.

    ``xi`` up to ``S = s* = a (1 / xi - 1 / 2)``, beyond it ``1 / u(S)``,
    ``u(S) = (S + a) / (2 a) + s*^2 / (2 a S)`` (continuous at ``s*``, where ``u`` has its
    least value ``1 / xi``). ``u(s) >= (1 - a / s) u(s - a) + 1`` for every ``s`` (``u`` itself
    turns it into an equality, and ``xi`` meets it up to ``s = a / xi > s*``): a row met at a
    step ``dl`` of ``|dl|_inf = s`` is met again on the next tick by the whole arm braking at
    the acceleration limit (``dl (1 - a / s)``), whose step bound is ``s - a``. For large
    ``S``, ``rho`` is nearly ``2 a / (S + a)``: the closing from which that braking stops within
    the gap.
    """
    cdef double knee = a * (1.0 / xi - 0.5)
    if speed <= knee:
        return xi
    return 1.0 / ((speed + a) / (2.0 * a) + knee * knee / (2.0 * a * speed))


def braking_share(double speed, double a, double xi):
    """``rho(S)`` of :func:`tick_problem`'s dampers (the fraction of a gap closed per tick)."""
    return _braking_share(speed, a, xi)


def braking_step(double room, double decel):
    """``S(D)``: the largest step after which an actuator stops within ``room`` (>= 0).

    Taking step ``s`` and then ``s - a, s - 2a, ...`` (``a = decel``) covers
    ``B(s) = sum_{j=0}^{K} (s - j a)``, ``K = floor(s / a)``; ``B`` is
    piecewise linear and increasing with ``B(K a) = a K (K + 1) / 2``, so with
    ``K`` the largest integer with ``a K (K + 1) / 2 <= D`` the answer is
    ``K a + (D - a K (K + 1) / 2) / (K + 1)``.
    """
    return _braking_step(room, decel)


def braking_distance(double step, double decel):
    """``B(s)``: the distance of step ``s`` followed by a stop at ``decel`` per tick."""
    cdef double k = floor(step / decel)
    return (k + 1.0) * step - decel * k * (k + 1.0) / 2.0


def screen_distance(double speed, double s, double a, double j1, double xi):
    """How far beyond the dampers' floor the next tick must measure pairs.

    From farther, a pair's row is left out of the next QP anyway (see
    :func:`tick_problem`), whatever its ``G = |g|_1 <= j1``. Its closing speed
    is at most ``min(speed, G s)`` and the next QP's step bound at most ``s + a``, so it
    needs ``gap >= (min(speed, G s) + a G) / rho(s + a)`` (:func:`braking_share`, at most
    ``xi``): largest at ``G = j1``; times 1.25, plus one tick's travel ``speed``.

    Parameters
    ----------
    speed : float
        The fastest point of the arm under the step taken (length unit per
        tick): the largest joint speed, which bounds every member's points.
    s : float
        The largest ``|dl|`` of that step.
    a : float
        The acceleration bound per tick (``PAR_MAX_CHANGE``).
    j1 : float
        A bound on ``|g|_1`` (:func:`tick_finish`).
    xi : float
        ``PAR_XI``.
    """
    return 1.25 * (fmin(speed, j1 * s) + a * j1) / _braking_share(s + a, a, xi) + speed


def screen_weights(const double[::1] dl_prev, const double[::1] par, double[::1] weights):
    """The self pairs' screen weights of the next tick: ``w_c = max(|dl_c| + a, v) / rho(S)``.

    ``v = PAR_MAX_STEP`` (the speed cap), ``a = PAR_MAX_CHANGE``, ``S = min(v, |dl|_inf + a)``
    the tick's step bound (:func:`tick_problem` at pace 1) and ``rho`` :func:`braking_share`.
    A pair whose row ``g`` has ``sum_c w_c |g_c| <= gap`` is left out of the tick's QP at
    every pace (``-g . dl_prev + a |g|_1 <= sum_c (|dl_c| + a) |g_c| <= rho(S) gap``, and
    ``rho`` only grows as the pace lowers ``S``) and is kept by every step within the speed
    cap, the emergency step's bound (``-g . dl <= v |g|_1 <= rho(S) gap``): measuring it
    changes no command (``vgt.kernels.self_clearance.pair_reach`` bounds that sum).

    Parameters
    ----------
    dl_prev : array, shape (m,)
        The last step.
    par : array, shape (PAR_SIZE,)
    weights : array, shape (m,)
        Output (per length unit of gap, so that ``W / gap`` compares with 1).
    """
    cdef Py_ssize_t m = dl_prev.shape[0], j
    cdef double a = par[PAR_MAX_CHANGE], cap = par[PAR_MAX_STEP], fastest = 0.0, inv
    if weights.shape[0] != m:
        raise ValueError(f"weights: expected {m} entries, got {weights.shape[0]}")
    for j in range(m):
        fastest = fmax(fastest, fabs(dl_prev[j]))
    inv = 1.0 / _braking_share(fmin(cap, fastest + a), a, par[PAR_XI])
    for j in range(m):
        weights[j] = fmax(fabs(dl_prev[j]) + a, cap) * inv


def tick_problem(const double[:, ::1] jp, const double[::1] tip, const double[::1] target,
                 const double[::1] ff, const double[:, ::1] jn, const double[::1] normal,
                 const double[::1] goal_normal, bint with_normal, const double[::1] l,
                 const double[::1] dl_prev, const double[:, ::1] rows, const double[::1] gap,
                 const double[::1] loss, const double[::1] par, double[:, ::1] hess, double[::1] grad,
                 double[::1] lower, double[::1] upper, double[::1] want, double[::1] room,
                 double[:, ::1] kept_rows, int64_t[::1] kept, bint emergency=False,
                 int pace=1):
    """The QP of one tick: ``min 1/2 x^T hess x - grad^T x``, ``lower <= (x, R x) <= upper``.

    ``R`` is the first ``count`` rows of ``kept_rows``: the damper rows that
    can bind this tick. A row ``g`` with ``-g . dl_prev + a |g|_1 <= rate``
    holds for every step within the acceleration bound (``|dl - dl_prev| <=
    a``), so it is left out. A row's rate is ``rho(S) gap - loss`` (``gap > 0``,
    :func:`braking_share`), ``S = min(vmax, |dl_prev|_inf + pace a)`` the step bound of
    this QP (every ``|dl|`` is within it); inside the buffer (``gap <= 0``) ``xi gap -
    loss`` (pushed out) or, for ``pace < 1``, ``-loss`` (no deeper).

    Parameters
    ----------
    jp : array, shape (3, m)
        Tip Jacobian (``m = 3 n`` actuators).
    tip, target : arrays, shape (3,)
        The tip now and its target (length unit).
    ff : array, shape (3,)
        The target's step since the last tick (zeros on the first); dropped
        when faster than the arm's fastest tip step.
    jn, normal, goal_normal : arrays, shapes (3, m), (3,), (3,)
        Normal Jacobian, the normal now and its (unit) target; read only with
        ``with_normal``.
    l, dl_prev : arrays, shape (m,)
        Actuator lengths now and the last step.
    rows, gap : arrays, shapes (r, m), (r,)
        The dampers' clearance Jacobian rows and their gaps ``d - d_s`` (length unit).
    loss : array, shape (r,)
        What each pair's clearance lost to the rows' linearisation on the
        last step (``>= 0``; the second-order terms): the row asks that much more.
    par : array, shape (PAR_SIZE,)
        The parameters (module docstring).
    hess : array, shape (m, m)
        Output: ``J_p^T J_p + w_n J_n^T J_n + lambda I``.
    grad : array, shape (m,)
        Output: ``J_p^T want + w_n J_n^T dn``.
    lower, upper : arrays, shape (m + r,)
        Outputs: the step's bounds (velocity, acceleration, stroke with braking
        room), then the kept dampers' ``-rate(gap) <= R x`` (upper ``1e30``).
    want : array, shape (3,)
        Output: the wanted tip step (feed-forward plus the braking-aware correction).
    room : array, shape (2 m,)
        Output: the braking-room bounds ``S(hi - l)``, then ``S(l - lo)``
        (``inf`` farther than ``PAR_ROOM_FULL``).
    kept_rows : array, shape (r, m)
        Output: the kept rows first.
    kept : array of int64, shape (r,)
        Output: their indices into ``rows`` first.
    emergency : bool
        The problem for when the tick's QP has no solution: the step's bounds
        without the acceleration bound (velocity and stroke with braking room
        only), every row kept, and no row asking more than that its clearance
        does not shrink (``lower <= 0``), so ``x = 0`` meets them all.
    pace : int
        ``1``: the step may speed up by one tick's acceleration (the tick's QP);
        ``0``: no actuator faster than the fastest of ``dl_prev``; ``-1``: every one
        at least one tick's deceleration slower than it (the arm braking as a whole, which
        keeps the rows of the tick before: :func:`braking_share`).

    Returns
    -------
    count : int
        The number of kept rows.
    """
    cdef Py_ssize_t m = jp.shape[1], r = rows.shape[0], i, j, c, count = 0
    cdef double gain = par[PAR_GAIN], a = par[PAR_MAX_CHANGE], vmax = par[PAR_MAX_STEP]
    cdef double lo = par[PAR_LO], hi = par[PAR_HI], full = par[PAR_ROOM_FULL]
    cdef double xi = par[PAR_XI], wn = par[PAR_NORMAL_WEIGHT]
    cdef double e0 = target[0] - tip[0], e1 = target[1] - tip[1], e2 = target[2] - tip[2]
    cdef double err = sqrt(e0 * e0 + e1 * e1 + e2 * e2), reach = 0.0, fast = 0.0, cols = 0.0
    cdef double s, corr, brake, lam, up, dn, g, cap, rate, closing, fastest = 0.0, bound, share
    cdef double dn0 = 0.0, dn1 = 0.0, dn2 = 0.0
    for j in range(m):
        fastest = fmax(fastest, fabs(dl_prev[j]))
    # the largest |dl| this QP allows: the speed cap, one tick's acceleration above the last
    # step, or (braking) one tick's deceleration below it
    bound = fmin(vmax, fmax(fastest + pace * a, 0.0))
    share = _braking_share(bound, a, xi)
    for j in range(m):
        s = jp[0, j] * jp[0, j] + jp[1, j] * jp[1, j] + jp[2, j] * jp[2, j]
        cols += s
        fast += sqrt(s)
    fast *= vmax
    if ff[0] * ff[0] + ff[1] * ff[1] + ff[2] * ff[2] > fast * fast:  # a jump, not a motion
        want[0] = 0.0
        want[1] = 0.0
        want[2] = 0.0
    else:
        want[0] = ff[0]
        want[1] = ff[1]
        want[2] = ff[2]
    if err > 0.0:
        for j in range(m):
            reach += fabs(jp[0, j] * e0 + jp[1, j] * e1 + jp[2, j] * e2)
        reach /= err  # |J^T u|_1
        brake = sqrt(2.0 * 0.5 * a * reach * err)
        corr = fmin(fmin(gain * err, brake), vmax * reach) / err
        want[0] += corr * e0
        want[1] += corr * e1
        want[2] += corr * e2
    lam = par[PAR_DAMPING] * cols / m
    if with_normal:
        g = par[PAR_NORMAL_GAIN]
        dn0 = g * (goal_normal[0] - normal[0])
        dn1 = g * (goal_normal[1] - normal[1])
        dn2 = g * (goal_normal[2] - normal[2])
    for i in range(m):
        for j in range(i + 1):
            s = 0.0
            for c in range(3):
                s += jp[c, i] * jp[c, j]
            if with_normal:
                for c in range(3):
                    s += wn * jn[c, i] * jn[c, j]
            hess[i, j] = s
            hess[j, i] = s
        hess[i, i] += lam
        s = jp[0, i] * want[0] + jp[1, i] * want[1] + jp[2, i] * want[2]
        if with_normal:
            s += wn * (jn[0, i] * dn0 + jn[1, i] * dn1 + jn[2, i] * dn2)
        grad[i] = s
    for i in range(m):
        up = hi - l[i]
        dn = l[i] - lo
        room[i] = _braking_step(up, a) if up < full else INFINITY
        room[m + i] = _braking_step(dn, a) if dn < full else INFINITY
        if emergency:
            upper[i] = fmin(vmax, room[i])
            lower[i] = fmax(-vmax, -room[m + i])
        else:
            upper[i] = fmin(fmin(bound, dl_prev[i] + a), room[i])
            lower[i] = fmax(fmax(-bound, dl_prev[i] - a), -room[m + i])
        if lower[i] > upper[i]:  # rounding only: the bounds are never empty
            lower[i] = upper[i]
    for i in range(r):
        cap = 0.0
        closing = 0.0
        for j in range(m):
            cap += fabs(rows[i, j])
            closing -= rows[i, j] * dl_prev[j]
        if gap[i] > 0.0:
            rate = share * gap[i]
        elif pace < 1:
            rate = 0.0  # inside the buffer, holding or braking: no deeper
        else:
            rate = xi * gap[i]  # inside the buffer: pushed out
        rate -= loss[i]
        if emergency:
            rate = fmax(rate, 0.0)
        elif closing + a * cap <= rate:  # holds for every step within the acceleration bound
            continue
        for j in range(m):
            kept_rows[count, j] = rows[i, j]
        kept[count] = i
        lower[m + count] = -rate
        upper[m + count] = NO_BOUND
        count += 1
    return count


cpdef double rate_bound(const double[:, ::1] jp, const double[:, ::1] omega,
                        double batten) nogil:
    """``J_1``, a bound on ``|g|_1`` of every pair's clearance row (length per length).

    The column norms of the tip Jacobian ``jp`` (3, m) plus ``batten`` times
    those of the frame rates ``omega`` (3, m).
    """
    cdef Py_ssize_t i
    cdef double j1 = 0.0
    for i in range(jp.shape[1]):
        j1 += sqrt(jp[0, i] * jp[0, i] + jp[1, i] * jp[1, i] + jp[2, i] * jp[2, i])
        j1 += batten * sqrt(
            omega[0, i] * omega[0, i] + omega[1, i] * omega[1, i] + omega[2, i] * omega[2, i]
        )
    return j1


def tick_finish(const double[:, ::1] jp, const double[:, ::1] omega, const double[::1] want,
                const double[::1] x, bint solved, const double[::1] l, const double[::1] dl_prev,
                const double[:, ::1] rows, const double[::1] lower, const double[::1] upper,
                const double[::1] room, const double[::1] par, double[::1] dl,
                double[::1] l_new):
    """The command of one tick from the QP's step ``x`` (or a braking step without one).

    Parameters
    ----------
    jp, omega : arrays, shape (3, m)
        Tip Jacobian and frame rates of this tick's configuration.
    want : array, shape (3,)
        The wanted tip step (:func:`tick_problem`).
    x : array, shape (m,)
        The QP's step; read only when ``solved``. Without it every actuator
        slows by one tick's deceleration.
    l, dl_prev : arrays, shape (m,)
    rows, lower, upper, room : arrays
        As :func:`tick_problem` filled them (the kept rows).
    par : array, shape (PAR_SIZE,)
    dl, l_new : arrays, shape (m,)
        Outputs: the step, clipped into its bounds (the solver's rounding)
        and the stroke, and the commanded lengths ``l + dl``.

    Returns
    -------
    code : int
        ``TICK_*``: what held the step back (``TICK_TRACKING`` when the tip
        step is within half of ``want``).
    step : float
        The largest ``|dl|``.
    j1 : float
        :func:`rate_bound` of ``jp`` and ``omega``.
    """
    cdef Py_ssize_t m = jp.shape[1], r = rows.shape[0], i, j
    cdef double a = par[PAR_MAX_CHANGE], vmax = par[PAR_MAX_STEP]
    cdef double lo = par[PAR_LO], hi = par[PAR_HI], tol = 1e-9 * (hi - lo)
    cdef double v, big = 0.0, j1 = 0.0, m0 = 0.0, m1 = 0.0, m2 = 0.0, size, miss, s
    cdef bint held_by_row = False, held_by_stroke = False, accelerating = False
    j1 = rate_bound(jp, omega, par[PAR_BATTEN])
    for i in range(m):
        if solved:
            v = x[i]
        elif dl_prev[i] > 0.0:
            v = fmax(dl_prev[i] - a, 0.0)
        else:
            v = fmin(dl_prev[i] + a, 0.0)
        v = fmin(fmax(v, lower[i]), upper[i])
        l_new[i] = fmin(fmax(l[i] + v, lo), hi)
        dl[i] = l_new[i] - l[i]
        big = fmax(big, fabs(dl[i]))
        m0 += jp[0, i] * dl[i]
        m1 += jp[1, i] * dl[i]
        m2 += jp[2, i] * dl[i]
        if (dl[i] >= room[i] - tol and room[i] < vmax) or (
            dl[i] <= -room[m + i] + tol and room[m + i] < vmax
        ):
            held_by_stroke = True
        if fabs(dl[i] - dl_prev[i]) >= a - tol:
            accelerating = True
    if not solved:
        return TICK_BLOCKED, big, j1
    size = sqrt(want[0] * want[0] + want[1] * want[1] + want[2] * want[2])
    m0 -= want[0]
    m1 -= want[1]
    m2 -= want[2]
    miss = sqrt(m0 * m0 + m1 * m1 + m2 * m2)
    if size <= 1e-12 or miss <= 0.5 * size:
        return TICK_TRACKING, big, j1
    for i in range(r):
        s = 0.0
        for j in range(m):
            s += rows[i, j] * dl[j]
        if s <= lower[m + i] + tol:
            held_by_row = True
            break
    if held_by_row:
        return TICK_BLOCKED, big, j1
    if held_by_stroke:
        return TICK_LIMIT, big, j1
    if accelerating:
        return TICK_ACCELERATING, big, j1
    return TICK_NO_PROGRESS, big, j1
