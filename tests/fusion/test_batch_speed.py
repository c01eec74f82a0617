"""The batch path made faster must give the same numbers (docs/benchmarks/fusion.md, "Speed").

`centred_average` was numpy and scipy's lfilter; it is now one compiled loop. The reference below
is that numpy form, kept here to compare: the two agree to float rounding on a tumbling board's
force, with missing samples and a cut (saturated gyro) in it.
"""

import numpy as np
from scipy.signal import lfilter, lfilter_zi

from fusion.attitude import (
    FORWARD_STORED,
    FilterParams,
    filter_step,
    forward,
    forward_arrays,
    forward_frame,
    new_state,
    unpack_upper,
)
from fusion.estimation import butterworth2_coefficients, centred_average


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
    """The filter sample by sample (filter_step): its frame, flags and P after every sample."""
    n = t.shape[0]
    st, P, work = new_state()
    qgs, flags, ps = np.zeros((n, 4)), np.zeros(n, dtype=np.int64), np.zeros((n, 6, 6))
    for k in range(n):
        dt = t[k] - t[k - 1] if k > 0 else 0.0
        flags[k] = filter_step(st, P, gyro[k], y[k], mag[k], gps[k], ground[k], course[k], mref[k], dt, prm, work)
        qgs[k] = st.q_inertial[0]
        ps[k] = P
    return qgs, flags, ps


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
    qgs_ref, flags_ref, _ = _stepped(*inputs, prm)
    full = forward_arrays(n)
    forward(*inputs, prm, *(full[k] for k in FORWARD_STORED), full["st"], full["P"], full["work"])
    flags = np.zeros(n, dtype=np.int64)
    qgs = np.zeros((n, 4))
    forward_frame(*inputs, prm, flags, qgs, *new_state())
    assert np.array_equal(flags, flags_ref) and np.array_equal(full["flags"], flags_ref)
    assert np.array_equal(qgs, qgs_ref)


def test_forward_stores_the_covariance_exactly_as_its_upper_triangle():
    """forward keeps 21 numbers of P a sample: that is all of P only because every stage of the
    step writes P exactly symmetric (a rounding left in one half would be lost). Checked on every
    sample, through rest, standing, the field's updates and GPS fixes."""
    inputs = _moving_board()
    n = inputs[0].shape[0]
    prm = FilterParams().record()
    _, flags, ps_ref = _stepped(*inputs, prm)
    assert np.array_equal(ps_ref, np.swapaxes(ps_ref, 1, 2))
    assert len(set(flags.tolist())) > 3  # several stages ran
    full = forward_arrays(n)
    forward(*inputs, prm, *(full[k] for k in FORWARD_STORED), *new_state())
    got = np.empty((6, 6))
    for k in range(n):
        unpack_upper(full["ps"][k], got)
        assert np.array_equal(got, ps_ref[k]), k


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
