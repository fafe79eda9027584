r"""Time-optimal timing along a fixed path, with bounded jerk.

Given a path ``q(s)`` (C2, bounded third derivative), the timing ``s(t)`` is
built in two steps.

1. **TOPP-RA** (reachability analysis, the compiled
   ``vgt.kernels.motion.reachability_profile``; the ``toppra`` package is its
   test oracle) finds the time-optimal ``s(t)`` under the per-actuator
   velocity and acceleration limits, with rest at both ends. Its path
   acceleration ``s''`` is piecewise constant, so its jerk is unbounded.
2. **Bounded-jerk smoothing.** The path velocity is replaced by its moving
   average over a window ``tau``:

   .. math::
       \dot s_\tau(t) = \frac1\tau \int_{t-\tau}^{t} \dot s(u)\,du, \qquad
       \dddot s_\tau(t) = \frac{\ddot s(t) - \ddot s(t - \tau)}{\tau},

   so the path jerk is at most ``(max s'' - min s'') / tau``; the motion ends
   ``tau`` later and is still at rest with zero acceleration at both ends. On
   a straight move with equal limits, a window ``tau = a / j`` turns the
   time-optimal trapezoid into the time-optimal jerk-limited S-curve exactly
   (duration ``d / v + v / a + a / j``), which is why this smoothing is used:
   it costs nothing there, and on a curved path it costs about ``tau``.

The averaging can move the actuator rates ``q' s' ``, ``q'' s'^2 + q' s''``
and ``q''' s'^3 + 3 q'' s' s'' + q' s'''`` a little above the limits where the
path bends, so the result is checked on a dense time grid (at least 4000
samples, step at most 1 ms) and, while any rate exceeds ``target`` times its
limit, the limits given to TOPP-RA are lowered and ``tau`` is widened by the
measured excess. While the limits are being adjusted the check's step is
4 ms, at least 1000 samples (the adjustments need the shape of the excess,
not its last sample); a
timing that passes there is checked again at 1 ms, and only that check
passes it. The velocity limit is lowered *locally*, on the stretch of
path that each offending sample's window covers, so one sharp bend slows the
arm there and nowhere else; where the jerk comes from the path's bends
(``q''' s'^3 + 3 q'' s' s''``, which no window reduces) it is lowered by the
cube root of the excess. What is returned has passed that check.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import PPoly

from ..errors import PlanningError
from ..kernels import motion as kmotion

__all__ = ["PathTiming", "time_path"]

PathFn = Callable[[np.ndarray, int], np.ndarray]  # (s (k,), order) -> (k, d)

_CHUNK = 4096  # samples per block of the dense rate check
_DENSE = 1e-3  # s: the spacing of the check that passes a timing
_COARSE = 4e-3  # s: the spacing of the check while the limits are being adjusted


def _samples(duration: float, spacing: float) -> int:
    """Intervals of the check grid of a timing, each at most ``spacing`` long.

    At least 4000 for the check that passes a timing (``_DENSE``), 1000 for the coarse one.
    """
    return max(4000 if spacing <= _DENSE else 1000, int(np.ceil(duration / spacing)))


@dataclass(frozen=True)
class PathTiming:
    """A timing ``s(t)``, ``0 <= t <= duration``, of a path of length ``length``.

    Attributes
    ----------
    duration : float
        Seconds (TOPP-RA's duration plus ``tau``).
    tau : float
        Width of the moving average (s).
    length : float
        Path length ``s`` at the end.
    toppra_duration : float
        Duration of the TOPP-RA profile before smoothing (s).
    scale : tuple of float
        Factors applied to the velocity and acceleration limits given to TOPP-RA.
    peak_ratio : tuple of float
        Largest velocity, acceleration and jerk over their limits on the check grid.
    """

    duration: float
    tau: float
    length: float
    toppra_duration: float
    scale: tuple[float, float]
    peak_ratio: tuple[float, float, float]
    _sd: PPoly
    _s: PPoly
    _ss: PPoly
    _acc: PPoly  # the derivative of _sd

    def at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``s``, ``s'``, ``s''``, ``s'''`` at times ``t`` (clipped to ``[0, T]``), each (k,)."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        tau = self.tau
        s = self._position(t)
        sd = (self._s(t) - self._s(t - tau)) / tau
        sdd = (self._sd(t) - self._sd(t - tau)) / tau
        acc = self._acc
        sddd = (acc(t) - acc(t - tau)) / tau
        return s, sd, sdd, sddd

    def position(self, t) -> np.ndarray:
        """``s`` alone at times ``t`` (clipped to ``[0, T]``), shape (k,): as :meth:`at`."""
        return self._position(
            np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        )

    def _position(self, t: np.ndarray) -> np.ndarray:
        s = (self._ss(t) - self._ss(t - self.tau)) / self.tau
        s = np.clip(s, 0.0, self.length)
        s[t >= self.duration] = self.length
        return s


def _toppra_profile(path: PathFn, length: float, vlim, amax, grid: np.ndarray):
    """TOPP-RA's time-optimal path velocities ``s'`` at ``grid``, rest to rest.

    ``vlim`` (grid size, d) are velocity limits varying along the path, ``amax``
    (d,) the acceleration limits. The reachability analysis is the compiled
    ``vgt.kernels.motion.reachability_profile`` (interpolated acceleration
    rows, as the ``toppra`` package's default; the tests compare the two).
    """
    q1 = np.ascontiguousarray(path(grid, 1), dtype=float)
    q2 = np.ascontiguousarray(path(grid, 2), dtype=float)
    sd = np.empty(grid.size)
    sets = np.empty((grid.size, 2))
    status = kmotion.reachability_profile(
        np.ascontiguousarray(grid, dtype=float), q1, q2,
        np.ascontiguousarray(vlim, dtype=float), np.ascontiguousarray(amax, dtype=float), sd, sets,
    )  # fmt: skip
    if status != kmotion.PROFILE_OK or not np.all(np.isfinite(sd)):
        raise PlanningError("TOPP-RA found no parameterisation of the path within the limits")
    return sd


def _build(grid: np.ndarray, sd: np.ndarray, tau: float) -> tuple[PPoly, float]:
    """Raw ``s'(t)`` as a piecewise-linear PPoly on ``[-tau, T + tau]`` (zero outside [0, T])."""
    ds = np.diff(grid)
    dt = 2.0 * ds / np.maximum(sd[:-1] + sd[1:], 1e-300)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    total = float(t[-1])
    slope = np.diff(sd) / dt
    x = np.concatenate([[-tau], t, [total + tau]])
    c = np.zeros((2, x.size - 1))
    c[0, 1:-1], c[1, 1:-1] = slope, sd[:-1]
    return PPoly(c, x), total


def _timing(grid, sd, tau, length, scale=(1.0, 1.0), peaks=(0.0, 0.0, 0.0)) -> PathTiming:
    sd_poly, total = _build(grid, sd, tau)
    s_poly = sd_poly.antiderivative()
    return PathTiming(
        total + tau, tau, length, total, scale, peaks, sd_poly, s_poly, s_poly.antiderivative(),
        sd_poly.derivative(),
    )  # fmt: skip


def _rates(
    path: PathFn, timing: PathTiming, vmax, amax, jmax, pieces=None, spacing: float = _DENSE
) -> dict:
    """Per-sample ``|rate| / limit`` on a time grid (>= 4000 samples, <= ``spacing`` apart).

    Keys ``v``, ``a``, ``j`` (largest over the coordinates at each sample);
    ``bends``, the jerk of the path's bends alone, ``q''' s'^3 + 3 q'' s' s''``,
    which a wider window does not reduce; ``t``, the sample times. ``pieces``: the path as
    a piecewise cubic (:func:`time_path`), evaluated in the kernel.
    """
    n = _samples(timing.duration, spacing)
    t = np.linspace(0.0, timing.duration, n + 1)
    out = {}
    ratios = np.empty((t.size, 4))
    c = np.ascontiguousarray
    vlim, alim, jlim = (c(x, dtype=float) for x in (vmax, amax, jmax))
    if pieces is not None:  # a piecewise cubic: its derivatives in the kernel too
        s, sd, sdd, sddd = timing.at(t)
        breaks, coeffs = (c(x, dtype=float) for x in pieces)
        kmotion.cubic_rate_ratios(
            breaks, coeffs, c(s), c(sd), c(sdd), c(sddd), vlim, alim, jlim, ratios
        )
    for lo in range(0, t.size if pieces is None else 0, _CHUNK):  # chunks: (k, d) stay small
        sl = slice(lo, lo + _CHUNK)
        s, sd, sdd, sddd = timing.at(t[sl])
        q1, q2, q3 = (c(path(s, k), dtype=float) for k in (1, 2, 3))
        kmotion.rate_ratios(q1, q2, q3, c(sd), c(sdd), c(sddd), vlim, alim, jlim, ratios[sl])
    for k, key in enumerate(("v", "a", "j", "bends")):
        out[key] = ratios[:, k]
    out["t"] = t
    return out


def _lower_locally(
    scale: np.ndarray, grid: np.ndarray, r: dict, timing: PathTiming, target: float, aim: float
) -> None:
    """Lower the velocity limit's factor near every sample that needs it (in place).

    A sample whose velocity is over ``target`` needs ``aim target / ratio``; one
    whose bends' jerk is over half of ``target`` needs the cube root of
    ``0.5 target / ratio`` (that jerk grows as ``s'^3``). The factor applies
    to the grid points in the sample's ``[lo, hi]``: the path parameters
    ``tau`` before and after it, the stretch on which a change of the
    velocity limit acts on that sample (evaluated at those samples only).
    """
    need = np.ones_like(r["v"])
    over = r["v"] > target
    need[over] = aim * target / r["v"][over]
    bent = (r["j"] > target) & (r["bends"] > 0.5 * target)
    need[bent] = np.minimum(need[bent], (0.5 * target / r["bends"][bent]) ** (1.0 / 3.0))
    idx = np.flatnonzero(need < 1.0)
    if idx.size == 0:
        return
    t = r["t"][idx]
    first = np.maximum(np.searchsorted(grid, timing.position(t - timing.tau)) - 1, 0)
    stop = np.minimum(np.searchsorted(grid, timing.position(t + timing.tau)) + 1, grid.size)
    count = np.maximum(stop - first, 0)
    owner = np.repeat(np.arange(idx.size), count)  # sample of each covered grid entry
    at = first[owner] + np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)
    least = np.ones_like(scale)  # smallest need over the samples covering each grid point
    np.minimum.at(least, at, need[idx][owner])
    np.minimum(scale, least * scale, out=scale)  # x -> c x is monotone: min of products


def time_path(
    path: PathFn,
    length: float,
    vmax,
    amax,
    jmax,
    *,
    knots=None,
    pieces=None,
    grid_points: int = 400,
    target: float = 0.999,
    max_rounds: int = 24,
) -> PathTiming:
    """Time-optimal (TOPP-RA) timing of a path, smoothed to bounded jerk and checked.

    Parameters
    ----------
    path : callable
        ``path(s, order)`` for ``s`` of shape (k,) returns the coordinates
        (``order`` 0) or their ``order``-th ``s``-derivative, shape (k, d), for
        ``order`` up to 3.
    length : float
        Path parameter at the end (> 0).
    vmax, amax, jmax : array, shape (d,)
        Limits per coordinate (per s, s^2, s^3); ``inf`` for none.
    knots : array, optional
        Parameters where the path's third derivative jumps; added to the grid.
    pieces : (array (K + 1,), array (4, K, d)), optional
        The same path as a piecewise cubic, breakpoints and coefficients in
        ``scipy.interpolate.PPoly``'s layout: the dense check then evaluates
        its derivatives in the kernel (``vgt.kernels.motion.cubic_rate_ratios``).
    grid_points : int
        TOPP-RA grid size.
    target : float
        Fraction of each limit the checked rates must stay below.
    max_rounds : int
        Limit of check-and-adjust rounds.

    Returns
    -------
    PathTiming

    Raises
    ------
    PlanningError
        When TOPP-RA fails or no round passes the check.
    """
    d = path(np.zeros(1), 0).shape[1]
    vmax, amax, jmax = (np.broadcast_to(np.asarray(x, float), (d,)) for x in (vmax, amax, jmax))
    grid = np.linspace(0.0, length, grid_points + 1)
    if knots is not None:
        grid = np.unique(np.concatenate([grid, np.clip(knots, 0.0, length)]))
    finite = np.isfinite(amax) & np.isfinite(jmax)
    tau = float((amax[finite] / jmax[finite]).max()) if finite.any() else 1e-3
    vscale, scale_a = np.ones(grid.size), 1.0
    spacing = _COARSE  # until a round passes: then the dense check decides
    for round_ in range(max_rounds):
        aim = 1.0 if round_ == 0 else 0.998  # later: a little below, the averaging moves it
        sd = _toppra_profile(path, length, vscale[:, None] * vmax, scale_a * amax, grid)
        timing = _timing(grid, sd, tau, length)
        r = _rates(path, timing, vmax, amax, jmax, pieces, spacing)
        peaks = (float(r["v"].max()), float(r["a"].max()), float(r["j"].max()))
        passed = max(peaks) <= target * (1.0 + 1e-9)  # rounding: a rescaled limit lands on it
        dense = _samples(timing.duration, spacing) >= _samples(timing.duration, _DENSE)
        if passed and not dense:  # the coarse grid passes it: check it densely
            spacing = _DENSE
            r = _rates(path, timing, vmax, amax, jmax, pieces, spacing)
            peaks = (float(r["v"].max()), float(r["a"].max()), float(r["j"].max()))
            passed = max(peaks) <= target * (1.0 + 1e-9)
        if passed:  # the timing built above, with its scale and peaks
            return replace(timing, scale=(float(vscale.min()), scale_a), peak_ratio=peaks)
        _lower_locally(vscale, grid, r, timing, target, aim)
        scale_a *= min(1.0, aim * target / peaks[1])
        over = r["j"] > target  # the window's own jerk, at least j - bends: widen it
        if over.any():
            room = target - np.minimum(r["bends"][over], 0.5 * target)
            tau *= max(1.0, float(((r["j"][over] - r["bends"][over]) / room).max()))
    raise PlanningError(
        f"no smooth timing within the limits after {max_rounds} rounds (peak velocity, "
        f"acceleration, jerk ratios {peaks[0]:.3g}, {peaks[1]:.3g}, {peaks[2]:.3g})"
    )
