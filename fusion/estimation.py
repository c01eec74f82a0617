"""The attitude filter over whole arrays: forward only (the live numbers), or the batch path of
two forward passes, a zero-phase average and the RTS smoother.

Pass 1, `fusion.attitude.forward_frame`, gives the quasi-inertial frame (gyro-only attitude with
the estimated drift; it stores only that and the flags); the specific force is averaged in that
frame by a second-order Butterworth low-pass run forward then backward (`centred_average`: zero
phase, so a longer window than the live filter can afford; `FilterParams.smooth_lowpass_order`); pass 2 uses that average as the measurement, and `fusion.smoother.smooth` runs backwards
over its stored states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fusion.attitude import (
    F_GYRO_BAD,
    F_REST,
    F_STILL,
    FORWARD_STORED,
    G0,
    FilterParams,
    _qrot,
    forward,
    forward_arrays,
    forward_compact,
    forward_frame,
    new_state,
)
from fusion.jit import jit
from fusion.motion_model import pass2_motion, resolved
from fusion.smoother import new_work, smooth
from fusion.stillness import RestNoise


def butterworth2_coefficients(tau_s: float, dt_s: float) -> np.ndarray:
    """(b0, b1, b2, a1, a2) of the second-order Butterworth low-pass VQF averages the force with
    (Laidig & Seel 2023; vqf's filterCoeffs): fc = sqrt(2) / (2 pi tau), bilinear transform."""
    fc_hz = math.sqrt(2.0) / (2.0 * math.pi) / tau_s
    c = math.tan(math.pi * fc_hz * dt_s)
    d = c * c + math.sqrt(2.0) * c + 1.0
    b0 = c * c / d
    return np.array([b0, 2.0 * b0, b0, 2.0 * (c * c - 1.0) / d, (1.0 - math.sqrt(2.0) * c + c * c) / d])


def centred_average(
    t: np.ndarray,
    y: np.ndarray,
    qg: np.ndarray,
    tau_s: float,
    breaks: np.ndarray | None = None,
    order: int = 1,
) -> np.ndarray:
    """y averaged in the quasi-inertial frame by a low-pass run forward then backward.

    Zero phase: the residual of a bounded-velocity motion is (v(t+T) - v(t-T)) / 2T, with no lag.
    order 1: a first-order low-pass of time constant tau_s; order 2: the second-order Butterworth
    of the same tau (`butterworth2_coefficients`), whose pass band reaches further (it follows the
    quasi-inertial frame's own drift) and whose stop band falls twice as steeply (it keeps more of
    a hand's or vehicle's own acceleration out). Missing samples are held from the last valid one.
    `breaks` (bool per sample, e.g. saturated gyro) cut the average: the quasi-inertial frame is not
    continuous across them.
    """
    if breaks is not None and breaks.any():
        out = np.empty_like(y)
        cuts = np.concatenate([[0], np.flatnonzero(breaks), [t.shape[0]]])
        for a, b in zip(cuts[:-1], cuts[1:]):
            if b > a:
                out[a:b] = centred_average(t[a:b], y[a:b], qg[a:b], tau_s, None, order) if b - a >= 2 else y[a:b]
        return out
    y64, qg64 = np.ascontiguousarray(y, dtype=np.float64), np.ascontiguousarray(qg)
    ok = np.empty(t.shape[0], dtype=np.bool_)
    if _rows_in_frame(y64, qg64, ok) < 2:
        return y.copy()
    dt = float(np.median(np.diff(t)))
    if order == 2:
        coef = butterworth2_coefficients(tau_s, dt)
    else:
        # the first-order low-pass as a biquad: y_k = alpha x_k + (1 - alpha) y_k-1 (b1 = b2 = a2 = 0
        # add and subtract exact zeros, so the same numbers as the recursion written out)
        alpha = 1.0 - np.exp(-dt / tau_s)
        coef = np.array([alpha, 0.0, 0.0, -(1.0 - alpha), 0.0])
    out = np.empty((t.shape[0], 3))
    _lowpass_in_frame(y64, qg64, ok, coef, order == 2, out)
    return out


@jit
def _rows_in_frame(y, qg, ok):
    """ok[k]: y's row k finite and pass 1's frame set there (not all zero); returns how many.

    What np.isfinite(y).all(axis=1) & (np.abs(qg).sum(axis=1) > 0) gave (a sum of magnitudes is
    over 0 in any order exactly when none is NaN and one is not 0), in one loop: numpy's
    reductions along the short axis took two thirds of the average's time.
    """
    count = 0
    for k in range(y.shape[0]):
        v = (
            math.isfinite(y[k, 0])
            and math.isfinite(y[k, 1])
            and math.isfinite(y[k, 2])
            and abs(qg[k, 0]) + abs(qg[k, 1]) + abs(qg[k, 2]) + abs(qg[k, 3]) > 0.0
        )
        ok[k] = v
        if v:
            count += 1
    return count


@jit
def _lowpass_in_frame(y, qg, ok, coef, second_order, out):
    """centred_average's loop (compiled): y rotated into the quasi-inertial frame (a missing sample
    held from the last valid one), a low-pass run forward from the first valid sample, then
    backward from the end, rotated back into each sample's body axes: the biquad coef (b0, b1, b2,
    a1, a2; transposed direct form II), its state at rest on the first sample of each direction (no
    start-up transient): the second-order Butterworth, or the first order written as one (the same
    arithmetic as the numpy/scipy form it replaced: tests/fusion/test_batch_speed.py compares them).

    One pass each way over the three axes together (three independent recurrences overlap; the
    rotations are done on the way in and out): the same operations per axis in the same order as
    an axis at a time, so the same numbers. out (N,3) takes the forward pass first; the backward
    pass reads each sample's before writing the result over it.
    """
    n = y.shape[0]
    first = -1
    for k in range(n):
        if ok[k]:
            first = k
            break
    if first < 0:
        for k in range(n):
            out[k, 0] = out[k, 1] = out[k, 2] = math.nan
        return
    # the force fed in at sample k: rotated, held from the last valid sample; before the first valid
    # one the second order is fed that sample, the first order zero (as the numpy form's gather)
    f0, f1, f2 = _qrot(qg[first, 0], qg[first, 1], qg[first, 2], qg[first, 3], y[first, 0], y[first, 1], y[first, 2])
    b0, b1, b2, a1, a2 = coef[0], coef[1], coef[2], coef[3], coef[4]
    h0, h1, h2 = (f0, f1, f2) if second_order else (0.0, 0.0, 0.0)
    # at rest on the first valid sample: the state a constant input f leaves
    z10, z11, z12 = f0 * (1.0 - b0), f1 * (1.0 - b0), f2 * (1.0 - b0)
    z20, z21, z22 = f0 * (b2 - a2), f1 * (b2 - a2), f2 * (b2 - a2)
    for k in range(n):
        if ok[k]:
            h0, h1, h2 = _qrot(qg[k, 0], qg[k, 1], qg[k, 2], qg[k, 3], y[k, 0], y[k, 1], y[k, 2])
        out[k, 0], z10, z20 = _biquad_step(h0, z10, z20, b0, b1, b2, a1, a2)
        out[k, 1], z11, z21 = _biquad_step(h1, z11, z21, b0, b1, b2, a1, a2)
        out[k, 2], z12, z22 = _biquad_step(h2, z12, z22, b0, b1, b2, a1, a2)
    h0, h1, h2 = out[n - 1, 0], out[n - 1, 1], out[n - 1, 2]
    z10, z11, z12 = h0 * (1.0 - b0), h1 * (1.0 - b0), h2 * (1.0 - b0)
    z20, z21, z22 = h0 * (b2 - a2), h1 * (b2 - a2), h2 * (b2 - a2)
    for k in range(n - 1, -1, -1):
        o0, z10, z20 = _biquad_step(out[k, 0], z10, z20, b0, b1, b2, a1, a2)
        o1, z11, z21 = _biquad_step(out[k, 1], z11, z21, b0, b1, b2, a1, a2)
        o2, z12, z22 = _biquad_step(out[k, 2], z12, z22, b0, b1, b2, a1, a2)
        if ok[k]:
            out[k, 0], out[k, 1], out[k, 2] = _qrot(qg[k, 0], -qg[k, 1], -qg[k, 2], -qg[k, 3], o0, o1, o2)
        else:
            out[k, 0] = out[k, 1] = out[k, 2] = math.nan


@jit(inline=True)
def _biquad_step(v, z1, z2, b0, b1, b2, a1, a2):
    """One sample of the biquad (transposed direct form II): (output, z1, z2 after it)."""
    o = b0 * v + z1
    return o, b1 * v - a1 * o + z2, b2 * v - a2 * o


def pass1_params(prm: np.recarray) -> np.recarray:
    """Pass 1's params: prm with the magnetometer and the GPS course off.

    Pass 1 is run for its quasi-inertial frame and the flags read before pass 2 overwrites them
    (F_GYRO_BAD: the average's cuts; F_REST: the norm at rest; F_STILL: the raw samples). The
    heading filter (`_heading_update`, `_course_update` in fusion.attitude) writes only north, the
    heading's variance, the field's reference, the mount's yaw and its own flags, and none of those reach the tilt, the
    drift, P or the frame: so they are the same to the bit without it, and the field's checks
    and north's update (about a sixth of the step) are not run
    (tests/fusion/test_batch_speed.py compares pass 1 with and without the field).
    """
    prm1 = prm.copy()
    prm1["use_mag"] = 0.0
    prm1["use_course"] = 0.0
    return prm1


def rest_sums(y_g: np.ndarray, flags: np.ndarray) -> tuple[float, int]:
    """The sum and count of the force's norm (g) where pass 1 found the sensor at rest (F_REST)."""
    norm = np.linalg.norm(y_g[(flags & F_REST) != 0], axis=1)
    norm = norm[np.isfinite(norm)]
    return float(norm.sum()), int(norm.size)


def rest_norm_g(total: float, count: int) -> float:
    """What the accelerometer reads for 1 g: the mean norm of the force at rest (`rest_sums`), 1
    without rest. A scale error the axes share (BROAD's trial 26 reads 1.005 g at rest) is not
    motion: the average divided by it has norm 1 wherever the force is gravity, so pass 2's motion
    envelope (|a| - 1)^2 sees only the motion. Its direction, the tilt measurement, is unchanged."""
    return total / count if count > 0 else 1.0


def held_gyro(gyro: np.ndarray) -> np.ndarray:
    """Missing readings replaced by the last present one (0 before any), as filter_step does."""
    bad = ~np.isfinite(gyro)
    if not bad.any():
        return gyro
    g = np.where(bad, 0.0, gyro)
    idx = np.where(~bad, np.arange(len(g))[:, None], 0)
    np.maximum.accumulate(idx, axis=0, out=idx)
    held = np.take_along_axis(g, idx, axis=0)
    first_valid = np.maximum.accumulate(~bad, axis=0)
    return np.where(first_valid, held, 0.0)


@dataclass
class AttitudeEstimate:
    """What the filter knows at every sample, in the paper's frames."""

    r: np.ndarray  # (N,3) up in body axes (third column of R)
    gyro_drift_rps: np.ndarray  # (N,3)
    psi_rad: np.ndarray  # (N,) paper heading (toward west), true if a declination was given
    p_rr: np.ndarray  # (N,3,3) covariance of r
    heading_var_rad2: np.ndarray  # (N,)
    flags: np.ndarray  # (N,) F_* bits of the forward pass
    smoothed: bool


def forward_estimate(
    t: np.ndarray,
    gyro: np.ndarray,
    y_g: np.ndarray,
    mag: np.ndarray,
    gps: np.ndarray,
    ground: np.ndarray,
    course: np.ndarray,
    mref: np.ndarray,
    prm: np.recarray,
    state: tuple,
    t_prev: float,
) -> AttitudeEstimate:
    """The forward filter alone over contiguous arrays (y in g, mref (N,3)), from `state`
    (`new_state()`, or what the previous chunk of the same file left, with its last time
    `t_prev`; NaN for a first chunk); `ground` per sample: 1 where a fix's speed is over the
    ground (0: an airspeed, flying); `course` (N,2): the GPS course (rad) and ground speed at the
    fixes (NaN between, `fusion.heading.course_rows`). The state is advanced in place."""
    n = t.shape[0]
    rs, bs, psi, prr6, ph = np.empty((n, 3)), np.empty((n, 3)), np.empty(n), np.empty((n, 6)), np.empty(n)
    flags = np.zeros(n, dtype=np.int64)
    forward_compact(
        t, gyro, y_g, mag, gps, ground, course, mref, prm, rs, bs, psi, prr6, ph, flags, *state, float(t_prev)
    )
    return _compact_estimate(rs, bs, psi, prr6, ph, flags)


def _estimate(xr, xb, psi, p_rr, ph, flags) -> AttitudeEstimate:
    """The forward pass's outputs; samples the filter never initialised (all-zero r) become NaN
    (the smoother writes its own, fusion.smoother._store_output)."""
    bad = ~np.any(xr != 0.0, axis=1)
    r = np.array(xr)
    r[bad] = np.nan
    psi[bad] = np.nan
    return AttitudeEstimate(
        r=r,
        gyro_drift_rps=np.array(xb),
        psi_rad=psi,
        p_rr=np.array(p_rr),
        heading_var_rad2=ph,
        flags=flags,
        smoothed=False,
    )


def magnetic_reference_rows(mag_reference: np.ndarray | None, n: int) -> np.ndarray:
    """(N,3) of (field norm uT, dip rad, declination rad) from a (3,) or (N,3) reference (None:
    learn norm and dip, no declination), always a new writable C-contiguous float64 array.

    Always a copy: a broadcast view is read-only, and for N = 1 `np.ascontiguousarray` returned
    it as it was (one row is contiguous whatever its strides), so numba compiled the filter a
    second time for a read-only array (tests/fusion/test_jit_cache.py).
    """
    if mag_reference is None:
        return np.tile(np.array([np.nan, np.nan, 0.0]), (n, 1))
    return np.array(np.broadcast_to(np.asarray(mag_reference, dtype=np.float64), (n, 3)), dtype=np.float64, order="C")


def _compact_estimate(rs, bs, psi, prr6, ph, flags) -> AttitudeEstimate:
    """`forward_compact`'s outputs as an estimate (P_rr's six terms as 3x3)."""
    p_rr = np.empty((rs.shape[0], 3, 3))
    p_rr[:, 0, 0], p_rr[:, 1, 1], p_rr[:, 2, 2] = prr6[:, 0], prr6[:, 1], prr6[:, 2]
    p_rr[:, 0, 1] = p_rr[:, 1, 0] = prr6[:, 3]
    p_rr[:, 0, 2] = p_rr[:, 2, 0] = prr6[:, 4]
    p_rr[:, 1, 2] = p_rr[:, 2, 1] = prr6[:, 5]
    return _estimate(rs, bs, psi, p_rr, ph, flags)


def forward_estimate_learning(
    t_s: np.ndarray,
    gyro_rps: np.ndarray,
    acc_mps2: np.ndarray,
    mag_ut: np.ndarray | None = None,
    gps_speed_mps: np.ndarray | None = None,
    mag_reference: np.ndarray | None = None,
    params: FilterParams | None = None,
    speed_is_ground: np.ndarray | None = None,
    course: np.ndarray | None = None,
) -> tuple[AttitudeEstimate, float]:
    """`estimate(smooth_pass=False)` as the live filter runs it: where params leave the gyro's noise
    to the data (gyro_noise_from_rest), its figure learnt as the samples come
    (fusion.stillness.RestNoise) and changed where the live engine changes it, so the numbers are
    fusion.stream's and fusion.chunked's. Returns the estimate and the figure at the end."""
    p = params or FilterParams()
    t, gyro, y, mag, gps, ground, crs, mref = _filter_inputs(
        t_s, gyro_rps, acc_mps2, mag_ut, gps_speed_mps, mag_reference, speed_is_ground, course
    )
    n = t.shape[0]
    changes = RestNoise(p.gyro_noise_density).feed(t, gyro, acc_mps2) if p.gyro_noise_from_rest else []
    if not changes:
        return forward_estimate(
            t, gyro, y, mag, gps, ground, crs, mref, p.record(), new_state(), np.nan
        ), p.gyro_noise_density
    # forward_estimate's run, cut where the figure changes: each piece into its rows of the outputs
    prm, (st, P, work) = p.record(), new_state()
    rs, bs, psi, prr6, ph = np.empty((n, 3)), np.empty((n, 3)), np.empty(n), np.empty((n, 6)), np.empty(n)
    flags = np.zeros(n, dtype=np.int64)
    cuts = [0] + [k for k, _ in changes if k < n] + [n]
    densities = [p.gyro_noise_density] + [d for _, d in changes]
    for a, b, density in zip(cuts[:-1], cuts[1:], densities):
        prm["gyro_noise_density"][0] = density
        inputs = (t[a:b], gyro[a:b], y[a:b], mag[a:b], gps[a:b], ground[a:b], crs[a:b], mref[a:b], prm)
        outputs = (rs[a:b], bs[a:b], psi[a:b], prr6[a:b], ph[a:b], flags[a:b])
        forward_compact(*inputs, *outputs, st, P, work, float(t[a - 1]) if a > 0 else np.nan)
    return _compact_estimate(rs, bs, psi, prr6, ph, flags), densities[-1]


def estimate(
    t_s: np.ndarray,
    gyro_rps: np.ndarray,
    acc_mps2: np.ndarray,
    mag_ut: np.ndarray | None = None,
    gps_speed_mps: np.ndarray | None = None,
    mag_reference: np.ndarray | None = None,
    params: FilterParams | None = None,
    smooth_pass: bool = True,
    speed_is_ground: np.ndarray | None = None,
    course: np.ndarray | None = None,
) -> AttitudeEstimate:
    """Run the filter over whole arrays: forward only, or forward plus RTS smoother.

    mag_reference: (3,) or (N,3) of (field norm uT, dip rad, declination rad), NaN norm/dip to learn them.
    gps_speed_mps: the speed along body X at each fix (NaN between); speed_is_ground (bool per sample,
    default all True): that speed is the GPS's over the ground, not an airspeed (only a ground
    speed gives the filter's velocity-difference measurement, fusion.attitude._velocity_difference).
    course: (N,2) of the GPS course over ground (clockwise from true north, rad) and ground speed
    (m/s) at the fixes, NaN between (`fusion.heading.course_rows`; None: no course).
    """
    if smooth_pass and np.shape(t_s)[0] > 1:
        parts = BatchParts(
            t_s, gyro_rps, acc_mps2, mag_ut, gps_speed_mps, mag_reference, params, speed_is_ground, course
        )
        for _ in parts:
            pass
        return parts.result
    t, gyro, y, mag, gps, ground, crs, mref = _filter_inputs(
        t_s, gyro_rps, acc_mps2, mag_ut, gps_speed_mps, mag_reference, speed_is_ground, course
    )
    return forward_estimate(
        t, gyro, y, mag, gps, ground, crs, mref, (params or FilterParams()).record(), new_state(), np.nan
    )


def _filter_inputs(t_s, gyro_rps, acc_mps2, mag_ut, gps_speed_mps, mag_reference, speed_is_ground, course=None):
    """The compiled filter's arrays: contiguous float64, y in g, the absent sensors as NaN."""
    t = np.ascontiguousarray(t_s, dtype=np.float64)
    n = t.shape[0]
    gyro = np.ascontiguousarray(gyro_rps, dtype=np.float64).reshape(n, 3)
    y = np.ascontiguousarray(acc_mps2, dtype=np.float64).reshape(n, 3) / G0
    mag = np.full((n, 3), np.nan) if mag_ut is None else np.ascontiguousarray(mag_ut, dtype=np.float64).reshape(n, 3)
    gps = np.full(n, np.nan) if gps_speed_mps is None else np.ascontiguousarray(gps_speed_mps, dtype=np.float64)
    ground = np.ones(n) if speed_is_ground is None else np.asarray(speed_is_ground, dtype=np.float64).reshape(n)
    return t, gyro, y, mag, gps, ground, course_input(course, n), magnetic_reference_rows(mag_reference, n)


def course_input(course: np.ndarray | None, n: int) -> np.ndarray:
    """The filter's (N,2) course rows (rad, m/s; NaN: none), a new C-contiguous float64 array."""
    if course is None:
        return np.full((n, 2), np.nan)
    return np.array(np.asarray(course, dtype=np.float64).reshape(n, 2), dtype=np.float64, order="C")


class BatchParts:
    """`estimate()`'s batch path (two forward passes, the zero-phase average, the RTS smoother) as
    its parts: iterating runs one part per step and yields its name; `result` is the estimate.

    estimate() runs it through; benchmarks/batch_stages.py times each part of the same code.
    """

    def __init__(
        self,
        t_s,
        gyro_rps,
        acc_mps2,
        mag_ut=None,
        gps_speed_mps=None,
        mag_reference=None,
        params=None,
        speed_is_ground=None,
        course=None,
    ):
        self._args = (t_s, gyro_rps, acc_mps2, mag_ut, gps_speed_mps, mag_reference, speed_is_ground, course)
        self._params = params or FilterParams()
        self.result: AttitudeEstimate | None = None

    def __iter__(self):
        gps_speed_mps = self._args[4]
        params = self._params
        t, gyro, y, mag, gps, ground, crs, mref = _filter_inputs(*self._args)
        prm = params.record()
        yield "inputs"
        out = forward_arrays(t.shape[0])
        yield "buffers"
        # pass 1: the forward filter, for its quasi-inertial frame; pass 2 with the specific force
        # averaged there by a zero-phase (forward-backward) low-pass instead of the causal one
        forward_frame(
            t,
            gyro,
            y,
            mag,
            gps,
            ground,
            crs,
            mref,
            pass1_params(prm),
            out["flags"],
            out["qgs"],
            out["st"],
            out["P"],
            out["work"],
        )
        yield "pass 1"
        p = prm[0]
        tau_s = p.smooth_lowpass_s if p.smooth_lowpass_s > 0.0 else p.acc_lowpass_s
        order = 2 if p.smooth_lowpass_order == 2.0 else 1
        y2 = centred_average(t, y, out["qgs"], tau_s, (out["flags"] & F_GYRO_BAD) != 0, order)
        yield "zero-phase average"
        y2 /= rest_norm_g(*rest_sums(y, out["flags"]))
        # standing still the sample is gravity: no average smears the braking into it. The sample
        # that ended each standing spell in pass 1 is kept raw too, so pass 2 leaves at the same one
        still1 = (out["flags"] & F_STILL) != 0
        raw = still1.copy()
        raw[1:] |= still1[:-1]
        y2[raw] = y[raw]
        yield "rest norm, raw at standstill"
        prm2 = prm.copy()
        prm2["acc_corr_s"] = p.acc_corr_s if p.acc_corr_s > 0.0 else tau_s
        prm2["acc_lowpass_s"] = 1e-9
        # who moves the sensor, from these arrays if the caller did not say (fuse() decides with the GPS)
        _pass2_motion(prm2, resolved(params, t, gyro, y, gps_speed_mps))
        yield "motion model"
        forward(t, gyro, y2, mag, gps, ground, crs, mref, prm2, *(out[k] for k in FORWARD_STORED), *new_state())
        yield "pass 2"
        self.result = yield from _smoothed_parts(t, gyro, prm2, out)


def _pass2_motion(prm2: np.recarray, params: FilterParams) -> None:
    """Pass 2's motion noise: that of the zero-phase average for the model params name (hand-held
    or vehicle, `fusion.motion_model.pass2_motion`), not the causal one's."""
    prm2["motion_acc_g"], prm2["motion_lever_m"] = pass2_motion(params)


def _smoothed(t: np.ndarray, gyro: np.ndarray, prm: np.recarray, out: dict) -> AttitudeEstimate:
    """The RTS smoother back over the second forward pass's arrays (`forward_arrays`), in place."""
    parts = _smoothed_parts(t, gyro, prm, out)
    while True:
        try:
            next(parts)
        except StopIteration as done:
            return done.value


def _smoothed_parts(t: np.ndarray, gyro: np.ndarray, prm: np.recarray, out: dict):
    """`_smoothed` by its parts (a generator yielding each part's name, returning the estimate)."""
    n = t.shape[0]
    psi, ph = np.zeros(n), np.zeros(n)
    r, drift, p_rr = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3))  # written by the smoother
    held = held_gyro(gyro)
    yield "smoother buffers, held gyro"
    smooth(
        t,
        held,
        prm,
        out["xs"],
        out["ps"],
        out["psi_filt"],
        out["phs"],
        out["psi_pred"],
        out["ph_pred"],
        psi,
        ph,
        out["flags"],
        new_work(),
        r,
        drift,
        p_rr,
    )
    yield "RTS smoother"
    ph += out["ph_mount"]  # the mount yaw's share, common to all samples: not smoothed away (attitude.forward)
    return AttitudeEstimate(
        r=r, gyro_drift_rps=drift, psi_rad=psi, p_rr=p_rr, heading_var_rad2=ph, flags=out["flags"], smoothed=True
    )


def _copy_state(state: tuple) -> tuple:
    """A filter state to run ahead with, leaving the original where it was."""
    return tuple(np.copy(part).view(np.recarray) if isinstance(part, np.recarray) else part.copy() for part in state)


class FixedLagSmoother:
    """`estimate`'s batch path (two forward passes, zero-phase average, RTS smoother) over a long
    recording in consecutive windows (fusion.windowed), in memory that does not grow with it.

    Each call gets `n_own` rows to commit followed by the lag, rows read ahead. Both forward
    passes go on over the own rows from the state the previous call left (so they are the whole
    recording's forward passes, given the same inputs), then over the lag from a copy of that
    state; the smoother runs back from the window's last sample, starting there from the
    filtered state as the whole-recording smoother does at the end. The zero-phase average reads
    the last `lead_s` of committed rows too (their frame and force, kept here). What the lag cuts
    off is the smoother's and the average's information from beyond it: it fades with the
    distance, and benchmarks/fixed_lag.py measures by how much.
    """

    def __init__(self, params: FilterParams | None = None, lead_s: float = 60.0):
        self._params = params or FilterParams()
        self._prm = self._params.record()
        self._prm1 = pass1_params(self._prm)
        p = self._prm[0]
        self._tau_s = p.smooth_lowpass_s if p.smooth_lowpass_s > 0.0 else p.acc_lowpass_s
        self._order = 2 if p.smooth_lowpass_order == 2.0 else 1
        self._prm2 = self._prm.copy()
        self._prm2["acc_corr_s"] = p.acc_corr_s if p.acc_corr_s > 0.0 else self._tau_s
        self._prm2["acc_lowpass_s"] = 1e-9
        self._motion_chosen = False  # pass 2's motion model: from the first window if params say auto
        self._lead_s = lead_s
        self._pass1 = new_state()
        self._pass2 = new_state()
        # the last lead_s of committed rows: t, force (g), pass 1's frame and flags
        self._tail = (np.empty(0), np.empty((0, 3)), np.empty((0, 4)), np.empty(0, dtype=np.int64))
        self._rest_sum, self._rest_n = 0.0, 0  # the force's norm at rest over the committed rows (g)

    def window(
        self,
        t_s: np.ndarray,
        gyro_rps: np.ndarray,
        acc_mps2: np.ndarray,
        mag_ut: np.ndarray | None,
        gps_speed_mps: np.ndarray | None,
        mag_reference: np.ndarray | None,
        speed_is_ground: np.ndarray | None,
        course: np.ndarray | None = None,
        *,
        n_own: int,
    ) -> AttitudeEstimate:
        """The smoothed estimate over the window (the rows after n_own provisional); commits n_own rows."""
        t = np.ascontiguousarray(t_s, dtype=np.float64)
        n = t.shape[0]
        gyro = np.ascontiguousarray(gyro_rps, dtype=np.float64).reshape(n, 3)
        y = np.ascontiguousarray(acc_mps2, dtype=np.float64).reshape(n, 3) / G0
        mag = np.full((n, 3), np.nan) if mag_ut is None else np.ascontiguousarray(mag_ut, dtype=np.float64)
        gps = np.full(n, np.nan) if gps_speed_mps is None else np.ascontiguousarray(gps_speed_mps, dtype=np.float64)
        ground = np.ones(n) if speed_is_ground is None else np.ascontiguousarray(speed_is_ground, dtype=np.float64)
        crs = course_input(course, n)
        mref = magnetic_reference_rows(mag_reference, n)
        if not self._motion_chosen:
            # a file's motion model is chosen once, on its first window (fusion.windowed decides it
            # there with the GPS speeds and passes it in params), and kept: pass 2 runs on through the file
            _pass2_motion(self._prm2, resolved(self._params, t, gyro, y, gps_speed_mps))
            self._motion_chosen = True
        inputs = (t, gyro, y, mag, gps, ground, crs, mref)
        b = n_own
        own = [np.ascontiguousarray(x[:b]) for x in inputs]
        lag = [np.ascontiguousarray(x[b:]) for x in inputs]
        out = forward_arrays(n)
        flags, qgs = out["flags"], out["qgs"]
        # pass 1: the quasi-inertial frame, the committed state over the own rows, a copy over the lag
        f1, q1 = flags[:b], qgs[:b]
        forward_frame(*own, self._prm1, f1, q1, *self._pass1)
        f1l, q1l = np.zeros(n - b, dtype=np.int64), np.zeros((n - b, 4))
        forward_frame(*lag, self._prm1, f1l, q1l, *_copy_state(self._pass1))
        flags[b:], qgs[b:] = f1l, q1l
        # the zero-phase average over the kept tail and the window, as estimate() does it
        tt, ty, tq, tf = self._tail
        m = tt.shape[0]
        t_all = np.concatenate([tt, t])
        y_all = np.concatenate([ty, y])
        f_all = np.concatenate([tf, flags])
        y2_all = centred_average(
            t_all, y_all, np.concatenate([tq, qgs]), self._tau_s, (f_all & F_GYRO_BAD) != 0, self._order
        )
        # the force's norm at rest over the committed rows and this window (the whole file's, given a
        # lag longer than the file), as estimate() divides by it
        total, count = rest_sums(y, flags)
        y2_all /= rest_norm_g(self._rest_sum + total, self._rest_n + count)
        own_total, own_count = rest_sums(y[:b], flags[:b])
        self._rest_sum += own_total
        self._rest_n += own_count
        still1 = (f_all & F_STILL) != 0
        raw = still1.copy()
        raw[1:] |= still1[:-1]
        y2_all[raw] = y_all[raw]
        y2 = np.ascontiguousarray(y2_all[m:])
        keep = int(np.searchsorted(t_all, t_all[m + b - 1] - self._lead_s, side="left")) if b else m
        self._tail = (
            t_all[keep : m + b],
            y_all[keep : m + b],
            np.concatenate([tq, qgs[:b]])[keep:],
            f_all[keep : m + b],
        )
        # pass 2: the committed state over the own rows, a copy over the lag
        head = [out[k][:b] for k in FORWARD_STORED]
        tail = [np.zeros_like(out[k][b:]) for k in FORWARD_STORED]
        forward(t[:b], gyro[:b], y2[:b], *own[3:], self._prm2, *head, *self._pass2)
        forward(*lag[:2], np.ascontiguousarray(y2[b:]), *lag[3:], self._prm2, *tail, *_copy_state(self._pass2))
        for k, part in zip(FORWARD_STORED, tail):
            out[k][b:] = part
        return _smoothed(t, gyro, self._prm2, out)
