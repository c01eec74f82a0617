"""The batch path made faster must give the same numbers (docs/benchmarks/fusion.md, "Speed").

`centred_average` was numpy and scipy's lfilter; it is now one compiled loop. The reference below
is that numpy form, kept here to compare: the two agree to float rounding on a tumbling board's
force, with missing samples and a cut (saturated gyro) in it.
"""

import numpy as np
from scipy.signal import lfilter, lfilter_zi

from fusion.attitude import FilterParams, forward, forward_arrays, forward_frame, new_state
from fusion.estimation import butterworth2_coefficients, centred_average

FORWARD_OUTPUTS = ("xs", "ps", "ns", "phs", "psi_pred", "ph_pred", "flags", "qgs")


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


def test_first_pass_frame_and_flags_equal_the_full_forward_pass():
    """Pass 1 stores only its quasi-inertial frame and flags (forward_frame): the same as forward's."""
    t, y, _ = _tumbling(n=3000)
    rng = np.random.default_rng(2)
    gyro = rng.normal(size=(3000, 3)) * 0.3
    gyro[1200] = np.nan
    n = t.shape[0]
    mag = np.full((n, 3), np.nan)
    gps = np.full(n, np.nan)
    ground = np.ones(n)
    mref = np.tile([np.nan, np.nan, 0.0], (n, 1))
    prm = FilterParams().record()
    full = forward_arrays(n)
    forward(
        t,
        gyro,
        y,
        mag,
        gps,
        ground,
        mref,
        prm,
        *(full[k] for k in FORWARD_OUTPUTS),
        full["st"],
        full["P"],
        full["work"],
    )
    flags = np.zeros(n, dtype=np.int64)
    qgs = np.zeros((n, 4))
    forward_frame(t, gyro, y, mag, gps, ground, mref, prm, flags, qgs, *new_state())
    assert np.array_equal(flags, full["flags"])
    assert np.array_equal(qgs, full["qgs"])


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
