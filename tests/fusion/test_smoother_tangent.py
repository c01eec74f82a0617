"""The RTS smoother on the tangent plane (fusion.smoother, 5x5) against the 6-state one it replaced
(tests/fusion/smoother6_reference.py, main before issue 13.3's S12, fed the 6x6 embeddings of the
same stored filter): the same smoothed r and covariance of r on a recording with rest, standing
with GPS, the magnetometer and steps whose gyro reading is missing or saturated."""

import numpy as np
import smoother6_reference as reference
from attitude_motion import make_motion

from fusion.attitude import (
    F_GYRO_BAD,
    F_REST,
    F_STILL,
    FORWARD_STORED,
    G0,
    STORED_BASIS,
    WORK_DTYPE,
    FilterParams,
    forward,
    forward_arrays,
    new_record,
    new_state,
    predict_tangent,
    unknown_rotation_variance,
)
from fusion.estimation import held_gyro
from fusion.smoother import new_work, smooth

GYRO_RANGE_RPS = 0.5  # the board turns at up to 0.4 rad/s


def _recording(rate=100.0):
    """40 s of a board tumbling (tests/fusion/attitude_motion.py) with a drifting gyro and a field:
    at rest for its first 5 s and from 15 to 25 s, standing by GPS (fixes at 1 Hz, in place
    while it moves), two missing gyro readings and a saturated one."""
    t = np.arange(0.0, 40.0, 1.0 / rate)
    moving = ((t > 5.0) & (t < 15.0)) | (t > 25.0)
    roll = 25.0 * np.sin(2 * np.pi * t / 7.0) * moving
    pitch = 15.0 * np.sin(2 * np.pi * t / 11.0 + 0.5) * moving
    heading = np.mod(30.0 + 40.0 * np.sin(2 * np.pi * t / 17.0) * moving, 360.0)
    s, _ = make_motion(t, roll, pitch, heading, gyro_bias_rps=(0.004, -0.003, 0.002), noise=1.0, seed=4)
    n = t.shape[0]
    gyro = s.gyro_rps.copy()
    gyro[[900, 2600]] = np.nan
    gyro[3000, 1] = GYRO_RANGE_RPS  # at the full scale: saturated
    gps = np.full(n, np.nan)
    gps[:: int(rate)] = 0.0  # it turns in place
    y = s.acc_mps2 / G0
    return t, gyro, y, s.mag_ut, gps, np.ones(n), np.full((n, 2), np.nan), np.tile([np.nan, np.nan, 0.0], (n, 1))


def _both(c_scales=(1.0, 2.0)):
    """The stored forward pass, the 6-state smoother with its variance along r scaled by each of
    c_scales, and the tangent one."""
    inputs = _recording()
    t, gyro = inputs[0], inputs[1]
    n = t.shape[0]
    prm = FilterParams(gyro_range_rps=GYRO_RANGE_RPS).record()
    out = forward_arrays(n)
    forward(*inputs, prm, *(out[k] for k in FORWARD_STORED), *new_state())
    held = held_gyro(gyro)
    priors = [out[k] for k in ("psi_filt", "phs", "psi_pred", "ph_pred")]
    ps6 = reference.embed_stored(out["ps"])
    runs = [(reference.smooth, ps6, reference.new_work(c)) for c in c_scales] + [(smooth, out["ps"], new_work())]
    results = []
    for run, ps, work in runs:
        xs = out["xs"].copy()
        psi, ph = np.zeros(n), np.zeros(n)
        r, b, prr = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
        run(t, held, prm, xs, ps, *priors, psi, ph, out["flags"], work, r, b, prr)
        results.append(dict(r=r, b=b, prr=prr, psi=psi, ph=ph))
    return out, results[:-1], results[-1]


def test_the_tangent_smoother_gives_the_6_state_smoothers_numbers():
    """r and the drift as the 6-state smoother's; its P_rr too once its variance c along r is taken
    out (main's P_rr is affine in c: 2 P(c) - P(2 c) removes it; the tangent smoother has no c),
    up to the second-order terms of the 6x6 form. Those: the 6x6 gain is 1 on the part along r of
    the difference to the smoothed k + 1, whose cross terms with the plane (the angle between the
    predicted and the smoothed r, times P) land on the filtered r's direction, projected onto the
    smoothed r's plane (the angle it moved): and the backward pass, P_s,k = P_f + G (...) G^T with G
    near I at rest, carries them on. Measured: 2.4e-3 of P_rr where the smoother moves r by 3 mrad
    for 9 s after the saturated step, 3e-5 typical."""
    out, (six, six2), five = _both()
    flags = out["flags"]
    # the recording has what it is meant to have
    assert ((flags & F_REST) != 0).sum() > 500 and ((flags & F_STILL) != 0).sum() > 500
    assert ((flags & F_GYRO_BAD) != 0).sum() >= 3
    ok = np.isfinite(six["r"][:, 0])
    assert ok.sum() > 3900 and np.array_equal(ok, np.isfinite(five["r"][:, 0]))
    # the smoother moved r from the filtered one (not a comparison of two copies of the filter)
    moved = np.linalg.norm(five["r"] - out["xs"][:, :3], axis=1)
    assert moved[ok].max() > 3e-3
    settled = ok & (np.arange(ok.size) >= 200)  # after the filter's first 2 s from its initial variance
    dr = np.linalg.norm(five["r"] - six["r"], axis=1)
    assert dr[settled].max() < 1e-8, dr[settled].max()  # measured 1.7e-10
    assert dr[ok].max() < 2e-7, dr[ok].max()  # the first 2 s, r moved by up to 6 mrad: 6e-8
    assert np.max(np.abs(five["b"][ok] - six["b"][ok])) < 1e-10
    scale = np.max(np.abs(five["prr"][ok]), axis=(1, 2))
    without_c = 2.0 * six["prr"] - six2["prr"]
    rel = np.max(np.abs(five["prr"][ok] - without_c[ok]), axis=(1, 2)) / scale
    assert rel.max() < 5e-3, rel.max()
    assert np.median(rel) < 1e-4, np.median(rel)
    with_c = np.max(np.abs(five["prr"][ok] - six["prr"][ok]), axis=(1, 2)) / scale
    assert with_c.max() > 1.0  # main's own c is not small: what is compared above is c-free
    assert np.array_equal(five["psi"], six["psi"], equal_nan=True)  # the heading's RTS is unchanged
    assert np.array_equal(five["ph"], six["ph"], equal_nan=True)


def _numpy_smoother(out, t, gyro, prm):
    """The tangent RTS in numpy, from its equations: the filter's `predict_tangent` from each
    filtered k, dtheta = Ep^T r_s / (r_p . r_s), D by R = Ep^T Es, G by an inverse, r moved and made
    unit, the basis turned by the smallest rotation onto it and P with M = E'^T E."""
    n = t.shape[0]
    p5 = np.zeros((n, 5, 5))
    iu = np.triu_indices(5)
    p5[:, iu[0], iu[1]] = out["ps"][:, :STORED_BASIS]
    p5[:, iu[1], iu[0]] = out["ps"][:, :STORED_BASIS]
    e = out["ps"][:, STORED_BASIS:].reshape(n, 2, 3)
    xs = out["xs"]
    r_out, prr = np.full((n, 3), np.nan), np.full((n, 3, 3), np.nan)
    rs, bs, es, ps = xs[-1, :3], xs[-1, 3:], e[-1], p5[-1]
    r_out[-1], prr[-1] = rs, es.T @ ps[:2, :2] @ es
    work = new_record(WORK_DTYPE)
    for k in range(n - 2, -1, -1):
        if not xs[k, :3].any():
            break
        rp, ep, pp, u = xs[k, :3].copy(), e[k].copy(), p5[k].copy(), gyro[k + 1] - xs[k, 3:]
        dt = t[k + 1] - t[k]
        predict_tangent(rp, ep, np.array([1.0, 0.0, 0.0]), pp, u, dt, prm[0], work[0])
        if out["flags"][k + 1] & F_GYRO_BAD:
            pp[:2, :2] += unknown_rotation_variance(u, dt, prm[0]) * np.eye(2)
        phi = np.eye(5)
        phi[:2, 2:] = work[0].a_tb
        dx = np.r_[ep @ rs / (rp @ rs), bs - xs[k, 3:]]
        to_pred = np.eye(5)
        to_pred[:2, :2] = ep @ es.T
        gain = p5[k] @ phi.T @ np.linalg.inv(pp)
        step = gain @ dx
        pk = p5[k] + gain @ (to_pred @ ps @ to_pred.T - pp) @ gain.T
        r = xs[k, :3] + e[k].T @ step[:2]
        r /= np.linalg.norm(r)
        m = np.cross(e[k][0], e[k][1])
        es = e[k] - np.outer(e[k] @ r, m + r) / (1.0 + m @ r)
        turn = np.eye(5)
        turn[:2, :2] = es @ e[k].T
        ps, rs, bs = turn @ pk @ turn.T, r, xs[k, 3:] + step[2:]
        r_out[k], prr[k] = rs, es.T @ ps[:2, :2] @ es
    return r_out, prr


def test_the_compiled_smoother_is_its_equations_in_numpy():
    out, _, five = _both(c_scales=())
    inputs = _recording()
    r, prr = _numpy_smoother(out, inputs[0], held_gyro(inputs[1]), FilterParams(gyro_range_rps=GYRO_RANGE_RPS).record())
    ok = np.isfinite(r[:, 0])
    assert ok.sum() > 3900 and np.array_equal(ok, np.isfinite(five["r"][:, 0]))
    assert np.max(np.abs(five["r"][ok] - r[ok])) < 1e-12
    scale = np.max(np.abs(prr[ok]), axis=(1, 2))
    assert np.max(np.max(np.abs(five["prr"][ok] - prr[ok]), axis=(1, 2)) / scale) < 1e-8


def test_the_smoothed_covariance_is_symmetric_positive_semidefinite_and_tangent():
    """P_rr = E P_tt E^T: symmetric, rank 2 with r its null direction, its two variances positive."""
    out, _, five = _both(c_scales=())
    ok = np.isfinite(five["r"][:, 0])
    prr, r = five["prr"][ok], five["r"][ok]
    assert np.array_equal(prr, np.swapaxes(prr, 1, 2))
    eig = np.linalg.eigvalsh(prr)
    assert np.all(eig[:, 1] > 0.0)
    assert np.all(np.abs(eig[:, 0]) < 1e-12 * eig[:, 2])
    assert np.max(np.abs(np.einsum("kij,kj->ki", prr, r))) < 1e-12 * np.max(eig)
    assert np.max(np.abs(np.linalg.norm(r, axis=1) - 1.0)) < 1e-12


def test_forward_stores_the_5x5_upper_triangle_and_an_orthonormal_basis_of_the_plane():
    out, _, _ = _both(c_scales=())
    ok = out["xs"][:, 0] != 0.0
    e = out["ps"][ok, STORED_BASIS:].reshape(-1, 2, 3)
    r = out["xs"][ok, :3]
    gram = e @ np.swapaxes(e, 1, 2)
    assert np.max(np.abs(gram - np.eye(2))) < 1e-12
    assert np.max(np.abs(np.einsum("kij,kj->ki", e, r))) < 1e-12
    assert np.max(np.abs(np.cross(e[:, 0], e[:, 1]) - r)) < 1e-12
