"""The tilt carried as 2 states on the sphere's tangent plane (P 5x5 over [dtheta, dw]) against the
6-state algebra it replaces (eq. 7's x = [r, dw] with a 6x6 P projected onto the plane after each
update): the same numbers, to rounding, and a basis that stays a basis."""

import numpy as np
import pytest
from smoother6_reference import predict, project_to_sphere

from fusion import jit
from fusion.attitude import (
    F_ACC_USED,
    F_COURSE_USED,
    F_GPS_COMP,
    F_GYRO_BAD,
    F_MAG_USED,
    F_REST,
    F_STILL,
    FilterParams,
    _update_drift,
    _update_tilt,
    covariance6,
    filter_step,
    forward_frame,
    new_state,
    predict_tangent,
    rebase_tangent,
)
from fusion.ekf_model import propagate


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _update6(x, P6, off, nu, rvar):
    """The 6-state filter's update of a 3-vector observing states off..off+2 (C = [I 0] or [0 I]),
    in numpy: K = P C^T (C P C^T + R)^-1, x += K nu, P -= K C P."""
    S = P6[off : off + 3, off : off + 3] + rvar * np.eye(3)
    K = np.linalg.solve(S, P6[off : off + 3, :]).T
    x += K @ nu
    P6 -= K @ P6[off : off + 3, :]
    P6[:] = 0.5 * (P6 + P6.T)


def _tilted_start(st, P):
    """A filter state by hand: r tilted, a basis of its plane, P as _init makes it."""
    s = st[0]
    r = _unit([0.3, -0.2, 0.93])
    e1 = _unit(np.cross(r, [0.0, 1.0, 0.0]))
    s.x[:] = [*r, 0.0, 0.0, 0.0]
    s.e[0] = e1
    s.e[1] = np.cross(r, e1)
    s.n[:] = e1
    P[:] = np.diag([0.03, 0.03, 3e-4, 3e-4, 3e-4])
    return r


def test_two_state_filter_equals_the_six_state_algebra_on_a_recording():
    """3000 samples at 100 Hz, turning, then at rest (drift updates), then turning again: each filter
    runs on its own, the 2-state one through the kernel's own stages (predict_tangent, _update_drift,
    _update_tilt, rebase_tangent), the 6-state one through the 6x6 prediction the smoother keeps
    (`predict`), the update in numpy and `project_to_sphere`. r agrees to 1e-9 rad and the 6x6
    embedding of P to 1e-9 of its size at every sample."""
    rng = np.random.default_rng(11)
    prm = FilterParams().record()
    p = prm[0]
    st, P5, work = new_state()
    s, wk = st[0], work[0]
    r_true = _tilted_start(st, P5).copy()
    x6 = s.x.copy()
    n6 = s.n.copy()
    P6 = covariance6(st, P5)
    rot, phi_rb, jr, tmp = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((6, 6))
    bias = np.array([0.01, -0.02, 0.015])
    dt = 0.01
    rvar = 0.003**2 * 20.0
    rest = range(1000, 1600)
    worst_r = worst_p = 0.0
    drift_alone = 0
    for k in range(3000):
        w_true = np.zeros(3) if k in rest else np.array([np.sin(k * 0.01), 0.7 * np.cos(k * 0.013), 0.5])
        w = w_true + bias + rng.normal(size=3) * 0.003
        r_true = propagate(np.r_[r_true, 0.0, 0.0, 0.0], w_true, dt)[:3]
        y = r_true + rng.normal(size=3) * 0.003
        # time update
        predict_tangent(s.x[0:3], s.e, s.n, P5, w - s.x[3:], dt, p, wk)
        predict(x6[0:3], n6, P6, w - x6[3:], dt, p, rot, phi_rb, jr, tmp)
        if k in rest:  # the gyro reads its drift
            rd = p.gyro_noise_density**2 / dt
            _update_drift(s, P5, *(w - s.x[3:]), rd, wk.gain)
            _update6(x6, P6, 3, w - x6[3:], rd)
        if k % 7 == 3 and k in rest:  # now and then no tilt update follows: r is settled alone
            drift_alone += 1
            rebase_tangent(s, P5)
            project_to_sphere(x6[0:3], P6)
        else:
            _update_tilt(s, P5, *(y - s.x[0:3]), rvar, wk.gain)
            _update6(x6, P6, 0, y - x6[0:3], rvar)
            project_to_sphere(x6[0:3], P6)
        worst_r = max(worst_r, np.max(np.abs(s.x[0:3] - x6[0:3])))
        got = covariance6(st, P5)
        worst_p = max(worst_p, np.max(np.abs(got - P6)) / np.max(np.abs(P6)))
        assert np.max(np.abs(s.x[3:] - x6[3:])) < 1e-9, k
    assert drift_alone > 50
    assert worst_r < 1e-9, worst_r
    assert worst_p < 1e-9, worst_p
    # and the tilt did move and settle: the comparison is not of two idle filters
    assert np.max(np.abs(s.x[3:] - bias)) < 2e-3


def _check_basis(s, tol):
    r, e = s.x[0:3], s.e
    gram = e @ e.T
    assert np.max(np.abs(gram - np.eye(2))) < tol
    assert np.max(np.abs(e @ r)) < tol
    assert np.max(np.abs(np.cross(e[0], e[1]) - r)) < tol  # right-handed: e1 x e2 = r


@pytest.mark.skipif(not jit.NUMBA_ENABLED, reason="a million steps: the compiled filter only")
def test_basis_stays_orthonormal_and_perpendicular_to_r_over_a_million_fast_steps():
    """No accelerometer (every step a time update alone, the basis only ever rotated): 1e6 steps at
    up to 6 rad/s about a wandering axis, checked after every 100,000."""
    n = 1_000_000
    rate = 100.0
    t = np.arange(n) / rate
    k = np.arange(n)
    gyro = np.stack([6.0 * np.sin(k * 1e-3), 4.0 * np.cos(k * 7e-4), 3.0 + np.sin(k * 3e-4)], axis=1)
    y = np.full((n, 3), np.nan)
    y[0] = [0.1, 0.2, 0.97]
    mag = np.full((n, 3), np.nan)
    gps = np.full(n, np.nan)
    ground = np.ones(n)
    mref = np.tile([np.nan, np.nan, 0.0], (n, 1))
    course = np.full((n, 2), np.nan)
    prm = FilterParams().record()
    st, P, work = new_state()
    flags = np.zeros(n, dtype=np.int64)
    qgs = np.zeros((n, 4))
    step = 100_000
    for a in range(0, n, step):
        sl = slice(a, a + step)
        forward_frame(
            t[sl],
            gyro[sl],
            y[sl],
            mag[sl],
            gps[sl],
            ground[sl],
            course[sl],
            mref[sl],
            prm,
            flags[sl],
            qgs[sl],
            st,
            P,
            work,
        )
        _check_basis(st[0], 1e-12)
        assert abs(np.linalg.norm(st[0].x[0:3]) - 1.0) < 1e-12
    assert not np.any(flags[1:] & F_ACC_USED)  # after the first sample, the time update alone ran


def _moving_board(n=4000, rate=100.0):
    """Turning, a gyro gap, a field throughout, GPS fixes at 1 Hz, and a stand with the GPS at 0: the
    force is gravity turned by the gyro's true rate."""
    rng = np.random.default_rng(3)
    t = np.arange(n) / rate
    k = np.arange(n)
    w_true = np.stack([0.2 * np.sin(k * 0.004), 0.3 * np.cos(k * 0.003), 0.1 * np.ones(n)], axis=1)
    w_true[1500:2300] = 0.0  # standing
    r = np.empty((n, 3))
    r[0] = _unit([0.1, -0.2, 1.0])
    for i in range(1, n):
        r[i] = propagate(np.r_[r[i - 1], 0.0, 0.0, 0.0], w_true[i], 1.0 / rate)[:3]
    gyro = w_true + rng.normal(size=(n, 3)) * 0.002
    gyro[1200:1203] = np.nan
    gyro[2900] = 20.0  # beyond the range the test gives: saturated
    y = r + rng.normal(size=(n, 3)) * 0.0005
    mag = np.tile([18.0, 0.0, -45.0], (n, 1)) + rng.normal(size=(n, 3)) * 0.3
    gps = np.full(n, np.nan)
    fix = np.arange(0, n, int(rate))
    gps[fix] = np.where((fix > 1500) & (fix < 2300), 0.0, 8.0)
    return t, gyro, y, mag, gps, np.ones(n), np.tile([np.nan, np.nan, 0.0], (n, 1))


def test_covariance_stays_symmetric_positive_definite_through_every_kind_of_step():
    """Sample by sample through rest, standing, GPS fixes (with and without the velocity
    difference), field and course updates and a missing and a saturated gyro: P (5x5) exactly symmetric and
    positive definite after every sample, the basis orthonormal and perpendicular to r."""
    t, gyro, y, mag, gps, ground, mref = _moving_board()
    seen = 0
    for speed_noise in (0.1, 0.0):
        prm = FilterParams(gyro_range_rps=10.0, gps_speed_noise_mps=speed_noise).record()
        st, P, work = new_state()
        for k in range(t.shape[0]):
            dt = t[k] - t[k - 1] if k > 0 else 0.0
            course = np.array([0.5, gps[k]] if gps[k] > 0.0 else [np.nan, np.nan])  # a fix's course, moving
            seen |= filter_step(st, P, gyro[k], y[k], mag[k], gps[k], ground[k], course, mref[k], dt, prm, work)
            assert np.array_equal(P, P.T), k
            assert np.linalg.eigvalsh(P)[0] > 0.0, k
            _check_basis(st[0], 1e-12)
    for flag in (F_REST, F_STILL, F_GPS_COMP, F_MAG_USED, F_GYRO_BAD, F_ACC_USED, F_COURSE_USED):
        assert seen & flag, flag
