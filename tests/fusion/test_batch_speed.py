"""The batch path made faster must give the same numbers (docs/benchmarks/fusion.md, "Speed").

`centred_average` was numpy and scipy's lfilter; it is now one compiled loop. The reference below
is that numpy form, kept here to compare: the two agree to float rounding on a tumbling board's
force, with missing samples and a cut (saturated gyro) in it.
"""

import numpy as np
from scipy.signal import lfilter, lfilter_zi

import fusion.estimation as estimation
from fusion.attitude import (
    F_COURSE_USED,
    F_GPS_COMP,
    F_GYRO_BAD,
    F_MAG_DISTURBED,
    F_MAG_USED,
    F_REST,
    F_STILL,
    FORWARD_STORED,
    STORED_BASIS,
    FilterParams,
    covariance6,
    filter_step,
    forward,
    forward_arrays,
    forward_frame,
    new_state,
)
from fusion.estimation import BatchParts, butterworth2_coefficients, centred_average, estimate, pass1_params


def _qrot_arrays(q, v):
    w, u = q[:, :1], q[:, 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def numpy_centred_average(t, y, qg, tau_s):
    """The batch's zero-phase average as it was written in numpy (before the compiled loop)."""
    n = t.shape[0]
    ok = np.isfinite(y).all(axis=1) & (np.abs(qg).sum(axis=1) > 0)
    a = _qrot_arrays(qg, np.where(ok[:, None], y, 0.0))
    a = a[np.maximum.accumulate(np.where(ok, np.arange(n), 0))]
    alpha = 1.0 - np.exp(-float(np.median(np.diff(t))) / tau_s)
    b, den = [alpha], [1.0, alpha - 1.0]
    fwd = lfilter(b, den, a, axis=0, zi=(1.0 - alpha) * a[np.argmax(ok)][None, :])[0]
    back = lfilter(b, den, fwd[::-1], axis=0, zi=(1.0 - alpha) * fwd[-1][None, :])[0][::-1]
    out = _qrot_arrays(qg * np.array([1.0, -1.0, -1.0, -1.0]), back)
    out[~ok] = np.nan
    return out


def _tumbling(n=4000, rate=100.0, seed=5):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    q = rng.normal(size=(n, 4)).cumsum(axis=0) * 0.01 + np.array([1.0, 0.0, 0.0, 0.0])
    q /= np.linalg.norm(q, axis=1)[:, None]
    y = rng.normal(size=(n, 3)) * 0.05 + np.array([0.0, 0.0, 1.0])
    y[[7, 300, 301, 2500]] = np.nan
    return t, y, q


def test_compiled_centred_average_equals_the_numpy_form():
    t, y, q = _tumbling()
    ref = numpy_centred_average(t, y, q, 3.0)
    got = centred_average(t, y, q, 3.0)
    assert np.array_equal(np.isnan(ref), np.isnan(got))
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


def test_compiled_centred_average_is_cut_at_breaks():
    t, y, q = _tumbling()
    breaks = np.zeros(t.shape[0], bool)
    breaks[1800] = True
    got = centred_average(t, y, q, 3.0, breaks)
    ref = np.concatenate(
        [
            numpy_centred_average(t[:1800], y[:1800], q[:1800], 3.0),
            numpy_centred_average(t[1800:], y[1800:], q[1800:], 3.0),
        ]
    )
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


def _stepped(t, gyro, y, mag, gps, ground, course, mref, prm):
    """The filter sample by sample (filter_step): its frame, flags, P (5x5, over the tilt on the
    tangent plane and the drift) and its 6x6 embedding after every sample."""
    n = t.shape[0]
    st, P, work = new_state()
    qgs, flags = np.zeros((n, 4)), np.zeros(n, dtype=np.int64)
    ps, p6s = np.zeros((n, 5, 5)), np.zeros((n, 6, 6))
    for k in range(n):
        dt = t[k] - t[k - 1] if k > 0 else 0.0
        flags[k] = filter_step(st, P, gyro[k], y[k], mag[k], gps[k], ground[k], course[k], mref[k], dt, prm, work)
        qgs[k] = st.q_inertial[0]
        ps[k] = P
        p6s[k] = covariance6(st, P)
    return qgs, flags, ps, p6s


def _moving_board(n=3000, rate=100.0):
    """The tumbling force with a gyro gap, a field and GPS fixes at 1 Hz, standing for a while."""
    t, y, _ = _tumbling(n=n, rate=rate)
    rng = np.random.default_rng(2)
    gyro = rng.normal(size=(n, 3)) * 0.3
    gyro[1200] = np.nan
    mag = np.tile([18.0, 0.0, -45.0], (n, 1)) + rng.normal(size=(n, 3)) * 0.3
    gps = np.full(n, np.nan)
    fix = np.arange(0, n, int(rate))
    gps[fix] = np.where((fix > 1500) & (fix < 2200), 0.0, 8.0)
    gyro[1500:2200] *= 0.001  # standing
    course = np.full((n, 2), np.nan)
    course[fix] = np.column_stack([np.full(fix.size, 0.7), gps[fix]])  # a course where moving: its update runs
    return t, gyro, y, mag, gps, np.ones(n), course, np.tile([np.nan, np.nan, 0.0], (n, 1))


def test_first_pass_frame_and_flags_equal_the_filter_step_by_step():
    """Pass 1 stores only its quasi-inertial frame and flags (forward_frame); pass 2 (forward) its
    states, P's upper triangle and the heading terms: the flags of both and the frame are the
    filter's own, sample by sample."""
    inputs = _moving_board()
    n = inputs[0].shape[0]
    prm = FilterParams().record()
    qgs_ref, flags_ref, _, _ = _stepped(*inputs, prm)
    full = forward_arrays(n)
    forward(*inputs, prm, *(full[k] for k in FORWARD_STORED), full["st"], full["P"], full["work"])
    flags = np.zeros(n, dtype=np.int64)
    qgs = np.zeros((n, 4))
    forward_frame(*inputs, prm, flags, qgs, *new_state())
    assert np.array_equal(flags, flags_ref) and np.array_equal(full["flags"], flags_ref)
    assert np.array_equal(qgs, qgs_ref)


def test_forward_stores_the_covariance_exactly_as_its_upper_triangle():
    """forward keeps 21 numbers a sample, the upper triangle of the 5x5 P and the basis of its
    tangent plane (what the smoother reads): that is all of P only because every stage of the step
    writes P exactly symmetric (a rounding left in one half would be lost). Checked on every sample,
    through rest, standing, the field's updates and GPS fixes, against the stepped filter's P and
    its 6x6 embedding (`covariance6`) rebuilt from what was stored."""
    inputs = _moving_board()
    n = inputs[0].shape[0]
    prm = FilterParams().record()
    _, flags, p5s, p6s = _stepped(*inputs, prm)
    assert np.array_equal(p5s, np.swapaxes(p5s, 1, 2))
    assert len(set(flags.tolist())) > 3  # several stages ran
    full = forward_arrays(n)
    forward(*inputs, prm, *(full[k] for k in FORWARD_STORED), *new_state())
    iu = np.triu_indices(5)
    st = new_state()[0]
    for k in range(n):
        got = np.empty((5, 5))
        got[iu] = full["ps"][k, :STORED_BASIS]
        got.T[iu] = full["ps"][k, :STORED_BASIS]
        assert np.array_equal(got, p5s[k]), k
        st.e[0] = full["ps"][k, STORED_BASIS:].reshape(2, 3)
        assert np.array_equal(covariance6(st, got), p6s[k]), k


def test_second_order_average_is_a_butterworth_run_forward_then_backward():
    """order=2 (the batch's default): VQF's second-order Butterworth (fc = sqrt(2) / (2 pi tau)),
    forward from rest on the first sample, then backward from rest on the last, in the frame."""
    t, y, q = _tumbling()
    c = butterworth2_coefficients(3.0, 0.01)
    b, den = c[:3], np.concatenate([[1.0], c[3:]])
    assert abs(b.sum() / den.sum() - 1.0) < 1e-9  # unit gain at 0 Hz (the sum of den cancels to 2e-5)
    n = t.shape[0]
    ok = np.isfinite(y).all(axis=1)
    a = _qrot_arrays(q, np.where(ok[:, None], y, 0.0))
    a = a[np.maximum.accumulate(np.where(ok, np.arange(n), 0))]
    zi = lfilter_zi(b, den)
    fwd = np.stack([lfilter(b, den, a[:, i], zi=zi * a[0, i])[0] for i in range(3)], axis=1)
    back = np.stack([lfilter(b, den, fwd[::-1, i], zi=zi * fwd[-1, i])[0][::-1] for i in range(3)], axis=1)
    ref = _qrot_arrays(q * np.array([1.0, -1.0, -1.0, -1.0]), back)
    ref[~ok] = np.nan
    got = centred_average(t, y, q, 3.0, order=2)
    assert np.array_equal(np.isnan(ref), np.isnan(got))
    # 1e-10 g: the biquad's poles sit 0.003 from 1 at 100 Hz, so rounding in the state grows ~100x
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10)
    assert not np.allclose(got[ok], centred_average(t, y, q, 3.0)[ok], atol=1e-6)


def _turning_in_a_field(n=10000, rate=100.0):
    """A board turning in the earth's field (gravity and the field in body axes from the integrated
    rate), at rest and standing (GPS speed 0) for two spells, with a gyro gap, a short and a lasting
    field disturbance (the second becomes the new reference), missing field samples, GPS at 1 Hz
    with its course while moving, and a declination that changes halfway."""
    rng = np.random.default_rng(11)
    t = np.arange(n) / rate
    gyro = np.stack([0.6 * np.sin(t / 0.7), 0.4 * np.sin(t / 1.1 + 1), 0.2 * np.sin(t / 0.5)], 1)
    still = np.zeros(n, bool)
    still[:1000] = True
    still[4000:5500] = True
    gyro[still] = 0.0
    body_to_earth = np.empty((n, 3, 3))
    rot = np.eye(3)
    for k in range(n):
        h = gyro[k] / rate
        a = np.linalg.norm(h)
        if a > 0:
            kx = np.array([[0, -h[2], h[1]], [h[2], 0, -h[0]], [-h[1], h[0], 0]]) / a
            rot = rot @ (np.eye(3) + np.sin(a) * kx + (1 - np.cos(a)) * kx @ kx)
        body_to_earth[k] = rot
    up = np.einsum("kji,j->ki", body_to_earth, [0.0, 0.0, 1.0])
    y = up + rng.normal(size=(n, 3)) * np.where(still, 0.001, 0.02)[:, None]
    mag = np.einsum("kji,j->ki", body_to_earth, [18.0, 0.0, -45.0]) + rng.normal(size=(n, 3)) * 0.3
    gyro += rng.normal(size=(n, 3)) * 0.002
    gyro[1200] = np.nan
    mag[2000:2100] *= 1.5
    mag[6500:] *= 1.3
    mag[3000:3010] = np.nan
    gps = np.full(n, np.nan)
    fix = np.arange(0, n, int(rate))
    gps[fix] = np.where(still[fix], 0.0, 8.0)
    course = np.full((n, 2), np.nan)  # the fixes' course over ground while moving (rad, m/s)
    moving_fix = fix[~still[fix]]
    course[moving_fix, 0], course[moving_fix, 1] = 0.3, 8.0
    mref = np.tile([np.nan, np.nan, 0.0], (n, 1))
    mref[3500:, 2] = 0.2
    return t, gyro, y, mag, gps, np.ones(n), course, mref


def test_first_pass_without_the_field_gives_the_same_frame_and_flags():
    """The batch runs pass 1 with the magnetometer and the GPS course off (`pass1_params`): the
    heading filter writes only north, its variance, the field's reference and the mount's yaw, so
    the frame, the state's tilt and drift, P, and the flags read before pass 2 overwrites them
    (gyro bad, rest, still) are the same to the bit as with both, which are used (and the field
    found disturbed) here."""
    inputs = _turning_in_a_field()
    n = inputs[0].shape[0]
    prm = FilterParams().record()
    runs = []
    for params in (prm, pass1_params(prm)):
        flags, qgs, state = np.zeros(n, dtype=np.int64), np.zeros((n, 4)), new_state()
        forward_frame(*inputs, params, flags, qgs, *state)
        runs.append((flags, qgs, state))
    (flags_mag, qgs_mag, (st_mag, p_mag, _)), (flags_off, qgs_off, (st_off, p_off, _)) = runs
    assert pass1_params(prm)["use_mag"][0] == 0.0 and prm["use_mag"][0] == 1.0
    assert pass1_params(prm)["use_course"][0] == 0.0 and prm["use_course"][0] == 1.0
    heading = F_MAG_USED | F_MAG_DISTURBED | F_COURSE_USED
    # the field and the course did something with them on, and nothing with them off
    assert (flags_mag & F_MAG_USED).any() and (flags_mag & F_MAG_DISTURBED).any()
    assert (flags_mag & F_COURSE_USED).any()
    assert not (flags_off & heading).any()
    assert not np.allclose(st_mag.n, st_off.n)
    read = F_GYRO_BAD | F_REST | F_STILL
    for flag in (F_GYRO_BAD, F_REST, F_STILL, F_GPS_COMP):
        assert (flags_mag & flag).any(), flag  # every flag pass 2's inputs read occurs
    assert np.array_equal(flags_mag & read, flags_off & read)
    assert np.array_equal(flags_mag & ~heading, flags_off)
    assert np.array_equal(qgs_mag, qgs_off)
    assert np.array_equal(st_mag.x, st_off.x) and np.array_equal(p_mag, p_off)


def test_batch_with_the_field_off_in_pass_1_is_the_batch_with_it_on(monkeypatch):
    """estimate()'s batch (pass 1 without the field) against the same parts with pass 1 run with
    it: every output is the same to the bit, and the heading is the field's (not the gyro's alone)."""
    t, gyro, y, mag, gps, ground, course, mref = _turning_in_a_field()
    kw = dict(speed_is_ground=ground.astype(bool), course=course)
    got = estimate(t, gyro, y * 9.80665, mag, gps, mref[0], **kw)
    steps = BatchParts(t, gyro, y * 9.80665, mag, gps, mref[0], **kw)
    monkeypatch.setattr(estimation, "pass1_params", lambda prm: prm)  # pass 1 as before: with the field
    for _ in steps:
        pass
    ref = steps.result
    assert (ref.flags & F_MAG_USED).any() and (ref.flags & F_COURSE_USED).any()
    for name in ("r", "gyro_drift_rps", "psi_rad", "p_rr", "heading_var_rad2", "flags"):
        assert np.array_equal(getattr(got, name), getattr(ref, name), equal_nan=True), name


def test_rows_in_the_frame_are_the_numpy_mask():
    """The average's valid rows (`_rows_in_frame`): y finite and pass 1's frame set, as the numpy
    mask it replaced, through NaN, infinities, signed zeros and tiny values in either array."""
    rng = np.random.default_rng(8)
    n = 4000
    specials = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 5e-324, -5e-324, 1.0])
    y = rng.normal(size=(n, 3))
    qg = rng.normal(size=(n, 4))
    pick_y, pick_q = rng.random((n, 3)) < 0.15, rng.random((n, 4)) < 0.4
    y[pick_y] = rng.choice(specials, size=pick_y.sum())
    qg[pick_q] = rng.choice(specials, size=pick_q.sum())
    qg[:300] = 0.0  # before pass 1 started
    qg[300:400] = -0.0
    ok = np.empty(n, dtype=np.bool_)
    count = getattr(estimation._rows_in_frame, "py_func", estimation._rows_in_frame)(y, qg, ok)
    want = np.isfinite(y).all(axis=1) & (np.abs(qg).sum(axis=1) > 0)
    assert np.array_equal(ok, want) and count == int(want.sum())
    assert 0 < count < n - 400
