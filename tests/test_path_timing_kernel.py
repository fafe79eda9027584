"""The compiled TOPP-RA (``vgt.kernels.motion.reachability_profile``) against ``toppra``.

Two independent implementations of the same reachability analysis (the
interpolated acceleration scheme, rest to rest) must give the same
controllable path velocities on the same grid; on a straight line the
profile is the closed-form velocity-acceleration trapezoid.
"""

from __future__ import annotations

import numpy as np
import pytest

from vgt.kernels import motion as kmotion
from vgt.motion.spline import ActuatorSpline

pytest.importorskip("toppra")
import toppra
import toppra.algorithm
import toppra.constraint


def _compiled(path, grid, vmax, amax):
    q1, q2 = path(grid, 1), path(grid, 2)
    vlim = np.tile(vmax, (grid.size, 1))
    sd, sets = np.empty(grid.size), np.empty((grid.size, 2))
    status = kmotion.reachability_profile(grid, q1, q2, vlim, amax, sd, sets)
    return status, sd


def _toppra(path, length, grid, vmax, amax):
    class _Path(toppra.interpolator.AbstractGeometricPath):
        def __call__(self, s, order=0):
            return path(np.atleast_1d(s), order)

        @property
        def dof(self):
            return vmax.size

        @property
        def path_interval(self):
            return np.array([0.0, length])

    cons = [
        toppra.constraint.JointVelocityConstraint(np.column_stack([-vmax, vmax])),
        toppra.constraint.JointAccelerationConstraint(np.column_stack([-amax, amax])),
    ]
    inst = toppra.algorithm.TOPPRA(cons, _Path(), gridpoints=grid)
    inst.compute_parameterization(0.0, 0.0)
    return inst.problem_data.sd_vec


@pytest.mark.parametrize(("seed", "modules"), [(0, 3), (1, 3), (2, 3), (3, 30)])
def test_profile_equals_toppra_on_a_spline(seed, modules):
    rng = np.random.default_rng(seed)
    configs = 580 + rng.normal(0, 30, (6, modules, 3))
    sp = ActuatorSpline(configs)
    grid = np.unique(np.concatenate([np.linspace(0, sp.length, 301), sp.knots]))
    d = sp.dof
    vmax, amax = np.full(d, 20.0), np.full(d, 40.0)
    status, sd = _compiled(sp.flat, grid, vmax, amax)
    assert status == kmotion.PROFILE_OK
    ref = _toppra(sp.flat, sp.length, grid, vmax, amax)
    assert np.all(np.isfinite(ref))
    assert np.abs(sd - ref).max() <= 1e-6 * ref.max()
    # every row of every stage holds at the profile (interpolated scheme)
    x = sd**2
    u = np.diff(x) / (2 * np.diff(grid))
    q1, q2 = sp.flat(grid, 1), sp.flat(grid, 2)
    acc0 = q1[:-1] * u[:, None] + q2[:-1] * x[:-1, None]
    acc1 = q1[1:] * u[:, None] + q2[1:] * x[1:, None]
    assert max(np.abs(acc0).max(), np.abs(acc1).max()) <= 40.0 * (1 + 1e-9)
    assert (np.abs(q1) * sd[:, None]).max() <= 20.0 * (1 + 1e-9)


def test_straight_line_is_the_trapezoid():
    u_dir = np.array([0.6, -0.8])
    length = 50.0

    def path(s, order):
        s = np.atleast_1d(s)
        if order == 0:
            return s[:, None] * u_dir
        return np.tile(u_dir, (s.size, 1)) if order == 1 else np.zeros((s.size, 2))

    grid = np.linspace(0.0, length, 501)
    status, sd = _compiled(path, grid, np.array([8.0, 8.0]), np.array([16.0, 16.0]))
    assert status == kmotion.PROFILE_OK
    # the limits of s: v = 8 / 0.8 = 10, a = 16 / 0.8 = 20 (the second coordinate binds)
    v, a = 10.0, 20.0
    closed = np.minimum(np.sqrt(2 * a * np.minimum(grid, length - grid)), v)
    assert np.abs(sd - closed).max() <= 1e-9 * v


def test_a_sharp_bend_caps_the_speed_by_its_centripetal_term():
    grid = np.linspace(0.0, 1.0, 11)
    q1 = np.ones((11, 1))
    q2 = np.full((11, 1), 1e6)  # a bend whose centripetal term no acceleration limit allows
    sd, sets = np.empty(11), np.empty((11, 2))
    vlim = np.full((11, 1), 1.0)
    status = kmotion.reachability_profile(grid, q1, q2, vlim, np.array([1.0]), sd, sets)
    assert status == kmotion.PROFILE_OK
    # |q'' s'^2| <= a alone allows s' <= sqrt(1 / 1e6) (q' s'' cancels only part of it)
    assert 0.0 < sd.max() <= 2e-3
    with pytest.raises(ValueError):
        kmotion.reachability_profile(grid, q1[:5], q2, vlim, np.array([1.0]), sd, sets)


def test_rate_ratios_equal_numpy_on_scipy_derivatives():
    """The dense check's two kernels against the rates in numpy from scipy's derivatives: the
    generic one on given derivatives, the cubic one evaluating the spline's pieces itself
    (samples on the breaks and beyond the ends included: clipped, as the spline clips)."""
    rng = np.random.default_rng(3)
    sp = ActuatorSpline(580 + rng.normal(0, 30, (7, 4, 3)))
    s = np.sort(np.concatenate([rng.uniform(-1.0, sp.length + 1.0, 500), sp.knots]))
    sd, sdd, sddd = rng.uniform(0, 2, s.size), rng.normal(0, 3, s.size), rng.normal(0, 9, s.size)
    vmax, amax, jmax = (rng.uniform(5, 50, sp.dof) for _ in range(3))
    q1, q2, q3 = (sp.flat(s, k) for k in (1, 2, 3))
    bends = q3 * sd[:, None] ** 3 + 3 * q2 * (sd * sdd)[:, None]
    want = np.column_stack([
        (np.abs(q1 * sd[:, None]) / vmax).max(1),
        (np.abs(q2 * sd[:, None] ** 2 + q1 * sdd[:, None]) / amax).max(1),
        (np.abs(bends + q1 * sddd[:, None]) / jmax).max(1),
        (np.abs(bends) / jmax).max(1),
    ])  # fmt: skip
    generic, cubic = np.empty((s.size, 4)), np.empty((s.size, 4))
    kmotion.rate_ratios(q1, q2, q3, sd, sdd, sddd, vmax, amax, jmax, generic)
    breaks, coeffs = sp.pieces
    kmotion.cubic_rate_ratios(breaks, coeffs, s, sd, sdd, sddd, vmax, amax, jmax, cubic)
    np.testing.assert_allclose(generic, want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cubic, want, rtol=1e-9, atol=1e-9)
