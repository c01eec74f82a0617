"""The 6-state RTS smoother as it was before the tangent plane (main at b6e80cf, fusion/smoother.py):
the reference tests/fusion/test_smoother_tangent.py checks `fusion.smoother.smooth` against.

It reads the filtered P as its 6x6 embedding (`embed_stored` makes that from what `forward` stores
now) and adds a variance c r r^T to make it invertible; its outputs are the same quantities.
"""

from __future__ import annotations

import math

import numpy as np

from fusion.attitude import (
    F_GYRO_BAD,
    STORED_BASIS,
    new_record,
    unknown_rotation_variance,
    unpack_upper,
)
from fusion.ekf_model import transition, unit_factor
from fusion.jit import jit

# The 6-state filter's own stages (fusion/attitude.py before the tangent plane), which the smoother
# below and tests/fusion/test_tangent_tilt.py use as the reference


@jit(inline=True)
def open_for_unknown_rotation(r, P, u, dt, p):
    """The same for a 6x6 P of eq. (7)'s x (the smoother's prediction): qx (I - r r^T) on P_rr."""
    qx = unknown_rotation_variance(u, dt, p)
    for i in range(3):
        for j in range(3):
            P[i, j] += qx * ((1.0 if i == j else 0.0) - r[i] * r[j])
    return qx


@jit(inline=True)
def predict(r, n, P, u, dt, p, rot, phi_rb, jr, tmp):
    """Time update over dt at bias-corrected rate u: r and n rotated exactly, P = Phi P Phi^T + Q,
    with the 6x6 P of eq. (7)'s x: the RTS smoother's prediction (fusion.smoother), which reads the
    filter's covariance in that form (`forward` stores it so). The filter's own: `predict_tangent`.

    Returns the half-angle terms of the step's rotation and the heading variance it adds.
    """
    ch, sh_t = transition(r, u, dt, rot, phi_rb, jr)
    r0 = rot[0, 0] * r[0] + rot[0, 1] * r[1] + rot[0, 2] * r[2]
    r1 = rot[1, 0] * r[0] + rot[1, 1] * r[1] + rot[1, 2] * r[2]
    r2 = rot[2, 0] * r[0] + rot[2, 1] * r[1] + rot[2, 2] * r[2]
    n0 = rot[0, 0] * n[0] + rot[0, 1] * n[1] + rot[0, 2] * n[2]
    n1 = rot[1, 0] * n[0] + rot[1, 1] * n[1] + rot[1, 2] * n[2]
    n2 = rot[2, 0] * n[0] + rot[2, 1] * n[1] + rot[2, 2] * n[2]
    f = unit_factor(r0 * r0 + r1 * r1 + r2 * r2)
    r[0], r[1], r[2] = r0 * f, r1 * f, r2 * f
    n[0], n[1], n[2] = n0, n1, n2
    # tmp = Phi P (rows 0-2 = rot P[0:3] + phi_rb P[3:6], rows 3-5 = P[3:6])
    for i in range(3):
        for j in range(6):
            tmp[i, j] = (
                rot[i, 0] * P[0, j]
                + rot[i, 1] * P[1, j]
                + rot[i, 2] * P[2, j]
                + phi_rb[i, 0] * P[3, j]
                + phi_rb[i, 1] * P[4, j]
                + phi_rb[i, 2] * P[5, j]
            )
    for i in range(3, 6):
        for j in range(6):
            tmp[i, j] = P[i, j]
    # P_rr' = (Phi P)_rr A^T + (Phi P)_rb B^T (symmetric), P_rb' = (Phi P)_rb, P_bb' = P_bb
    for i in range(3):
        for j in range(i, 3):
            v = (
                tmp[i, 0] * rot[j, 0]
                + tmp[i, 1] * rot[j, 1]
                + tmp[i, 2] * rot[j, 2]
                + tmp[i, 3] * phi_rb[j, 0]
                + tmp[i, 4] * phi_rb[j, 1]
                + tmp[i, 5] * phi_rb[j, 2]
            )
            P[i, j] = v
            P[j, i] = v
        for j in range(3, 6):
            P[i, j] = tmp[i, j]
            P[j, i] = tmp[i, j]
    # Q: angle noise from gyro white noise, scale error and integrated drift walk (Van Loan, first terms)
    un2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
    qg = p.gyro_noise_density * p.gyro_noise_density * dt
    qs = p.gyro_scale_error * p.gyro_scale_error * un2 * p.gyro_scale_corr_s * dt  # (scale error x |u|)^2, no sqrt
    qb = p.gyro_bias_walk * p.gyro_bias_walk
    qa = qg + qs + qb * dt * dt * dt / 3.0
    qx = -qb * dt * dt / 2.0
    for i in range(3):
        for j in range(3):
            P[i, j] += qa * ((1.0 if i == j else 0.0) - r[i] * r[j])
    # Q_rb = qx * [r x]
    P[0, 4] += -qx * r[2]
    P[0, 5] += qx * r[1]
    P[1, 3] += qx * r[2]
    P[1, 5] += -qx * r[0]
    P[2, 3] += -qx * r[1]
    P[2, 4] += qx * r[0]
    P[4, 0] += -qx * r[2]
    P[5, 0] += qx * r[1]
    P[3, 1] += qx * r[2]
    P[5, 1] += -qx * r[0]
    P[3, 2] += -qx * r[1]
    P[4, 2] += qx * r[0]
    for i in range(3, 6):
        P[i, i] += qb * dt
    # heading variance: same angle noise plus drift uncertainty about up
    pbu = 0.0
    for i in range(3):
        for j in range(3):
            pbu += r[i] * P[3 + i, 3 + j] * r[j]
    return ch, sh_t, qa + pbu * dt * dt


@jit(inline=True)
def project_to_sphere(r, P):
    """Renormalise r and keep P on the tangent plane of the sphere."""
    f = unit_factor(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    r[0] *= f
    r[1] *= f
    r[2] *= f
    # P <- T P T, T = diag(I - r r^T, I); P is symmetric (every update keeps it so exactly):
    # with d = P[:, :3] r and c = r^T P_rr r,
    # P_rr - r d_r^T - d_r r^T + c r r^T,  P_rb - r d_b^T,  P_bb unchanged
    d0 = P[0, 0] * r[0] + P[0, 1] * r[1] + P[0, 2] * r[2]
    d1 = P[1, 0] * r[0] + P[1, 1] * r[1] + P[1, 2] * r[2]
    d2 = P[2, 0] * r[0] + P[2, 1] * r[1] + P[2, 2] * r[2]
    c = d0 * r[0] + d1 * r[1] + d2 * r[2]
    for i in range(3):
        di = d0 if i == 0 else (d1 if i == 1 else d2)
        for j in range(i, 3):
            dj = d0 if j == 0 else (d1 if j == 1 else d2)
            v = P[i, j] - r[i] * dj - di * r[j] + c * r[i] * r[j]
            P[i, j] = v
            P[j, i] = v
    for j in range(3, 6):
        dj = P[j, 0] * r[0] + P[j, 1] * r[1] + P[j, 2] * r[2]
        for i in range(3):
            v = P[i, j] - r[i] * dj
            P[i, j] = v
            P[j, i] = v


# Scratch of the smoother's step
SMOOTH_WORK_DTYPE = np.dtype(
    [
        ("rot", "f8", (3, 3)),
        ("phi_rb", "f8", (3, 3)),
        ("jr", "f8", (3, 3)),
        ("phi_p", "f8", (6, 6)),  # Phi P_filtered
        ("p_filt", "f8", (6, 6)),
        ("p_pred", "f8", (6, 6)),  # both with the variance c added along r
        ("gain_t", "f8", (6, 6)),  # G^T = p_pred^-1 Phi p_filt
        ("diff", "f8", (6, 6)),
        ("x", "f8", (6,)),
        ("n", "f8", (3,)),
        ("dx", "f8", (6,)),
        ("u", "f8", (3,)),
        ("inv_diag", "f8", (6,)),  # reciprocals of the Cholesky factor's diagonal
        ("row", "f8", (6,)),  # one row of G dx or of G D G^T
        ("p_smoothed", "f8", (2, 6, 6)),  # smoothed P of samples k and k + 1, by turns (k % 2)
        ("c_scale", "f8"),  # the variance along r is c_scale (trace P_rr + 1e-12); main had 1
    ]
)


@jit(inline=True)
def _chol_solve6(a, bmat, out, inv):
    """out = a^-1 bmat for symmetric positive definite 6x6 a (a is overwritten by its factor).

    inv (6,) takes the reciprocals of the factor's diagonal: one division per row, not per element.
    """
    for j in range(6):
        s = a[j, j]
        for p in range(j):
            s -= a[j, p] * a[j, p]
        if s <= 0.0:
            s = 1e-300
        d = math.sqrt(s)
        a[j, j] = d
        rd = 1.0 / d
        inv[j] = rd
        for i in range(j + 1, 6):
            s2 = a[i, j]
            for p in range(j):
                s2 -= a[i, p] * a[j, p]
            a[i, j] = s2 * rd
    # both substitutions row by row for the six right-hand sides together: six independent sums
    # in registers instead of one column's chain after another (each sums the same terms in the
    # same order as before, so the result is the same to the bit)
    for i in range(6):
        s0, s1, s2, s3, s4, s5 = bmat[i, 0], bmat[i, 1], bmat[i, 2], bmat[i, 3], bmat[i, 4], bmat[i, 5]
        for p in range(i):
            s0, s1, s2, s3, s4, s5 = _minus_scaled_row(s0, s1, s2, s3, s4, s5, a[i, p], out, p)
        _store_row(out, i, s0, s1, s2, s3, s4, s5, inv[i])
    for i in range(5, -1, -1):
        s0, s1, s2, s3, s4, s5 = out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4], out[i, 5]
        for p in range(i + 1, 6):
            s0, s1, s2, s3, s4, s5 = _minus_scaled_row(s0, s1, s2, s3, s4, s5, a[p, i], out, p)
        _store_row(out, i, s0, s1, s2, s3, s4, s5, inv[i])


@jit(inline=True)
def _minus_scaled_row(s0, s1, s2, s3, s4, s5, f, out, p):
    """(s0 - f out[p, 0], ..., s5 - f out[p, 5]): one term of six substitution sums."""
    return (
        s0 - f * out[p, 0],
        s1 - f * out[p, 1],
        s2 - f * out[p, 2],
        s3 - f * out[p, 3],
        s4 - f * out[p, 4],
        s5 - f * out[p, 5],
    )


@jit(inline=True)
def _store_row(out, i, s0, s1, s2, s3, s4, s5, scale):
    out[i, 0] = s0 * scale
    out[i, 1] = s1 * scale
    out[i, 2] = s2 * scale
    out[i, 3] = s3 * scale
    out[i, 4] = s4 * scale
    out[i, 5] = s5 * scale


@jit(inline=True)
def _weighted_rows(w0, w1, w2, w3, w4, w5, rows, out):
    """out[j] = w0 rows[0, j] + ... + w5 rows[5, j], summed in that order from 0.0 (as a running
    sum over the rows would), the six columns' sums independent of each other."""
    for j in range(6):
        out[j] = (
            ((((0.0 + w0 * rows[0, j]) + w1 * rows[1, j]) + w2 * rows[2, j]) + w3 * rows[3, j]) + w4 * rows[4, j]
        ) + w5 * rows[5, j]


@jit(inline=True)
def _wrap(a):
    """a wrapped into [-pi, pi] (a + pi just under 2 pi rounds to pi): (a + pi) mod 2 pi - pi. The modulo (an fmod, a long division) is
    skipped where a + pi is already in [0, 2 pi): there it returns a + pi exactly, so the result
    is the same number (tests/fusion/test_smoother_algebra.py)."""
    x = a + math.pi
    if 0.0 <= x < 2.0 * math.pi:
        return x - math.pi
    return x % (2.0 * math.pi) - math.pi


@jit(inline=True)
def _unpack_along_r(packed, r, pf, pa, c_scale):
    """pf and pa = the filtered P (its upper triangle `packed`, as `forward` stores it) + c r r^T,
    c = the trace of P's block of r + 1e-12; returns c. One pass: unpacked, the variance along r
    added and copied. Each element's sum is P[i, j] + (c r[i]) r[j], as `unpack_upper` and then
    `pf[i, j] += c * r[i] * r[j]` element by element gave it (the mirrored one has r[j] first)."""
    c = (packed[0] + packed[6] + packed[11] + 1e-12) * c_scale
    m = 0
    for i in range(6):
        for j in range(i, 6):
            v = packed[m]
            upper = v
            lower = v
            if j < 3:
                upper = v + c * r[i] * r[j]
                lower = v + c * r[j] * r[i]
            pf[i, j] = upper
            pa[i, j] = upper
            pf[j, i] = lower
            pa[j, i] = lower
            m += 1
    return c


@jit(inline=True)
def _store_output(xs, pk, k, r_out, b_out, prr_out, psi_out):
    """Sample k's outputs, written while it is in cache: r (NaN where the filter never
    initialised it: all zero), the drift, the covariance of r, and a NaN heading where r is NaN."""
    unset = xs[k, 0] == 0.0 and xs[k, 1] == 0.0 and xs[k, 2] == 0.0
    for i in range(3):
        r_out[k, i] = math.nan if unset else xs[k, i]
        b_out[k, i] = xs[k, 3 + i]
        for j in range(3):
            prr_out[k, i, j] = pk[i, j]
    if unset:
        psi_out[k] = math.nan


@jit
def smooth(
    t, gyro, prm, xs, ps, psi_filt, phs, psi_pred, ph_pred, psi_out, ph_out, flags, scratch, r_out, b_out, prr_out
):
    """Rauch-Tung-Striebel pass over the forward results (`fusion.attitude.forward`), in place on xs.

    ps: the filtered covariances' upper triangles (21 a sample), read only; the smoothed one of
    the sample after is kept in scratch, since only its block of r is an output. scratch: a
    SMOOTH_WORK_DTYPE record (compiled code allocates nothing). r_out, b_out (N,3) and prr_out
    (N,3,3) take each sample's up vector, drift and covariance of r as soon as it is smoothed
    (`_store_output`).

    The forward transition and Q are recomputed exactly from the stored filtered state. P of r
    is singular along r; a variance c along r is added to both the filtered and the predicted
    covariance (the exact rotation maps one onto the other), which makes the gain well defined
    and leaves the tangent-plane smoother unchanged.
    """
    p = prm[0]
    sc = scratch[0]
    nsamp = t.shape[0]
    k0 = 0
    while k0 < nsamp and xs[k0, 0] == 0.0 and xs[k0, 1] == 0.0 and xs[k0, 2] == 0.0:
        k0 += 1
    pa = sc.p_pred
    gt = sc.gain_t
    pf = sc.p_filt
    tmp = sc.phi_p
    if k0 >= nsamp:
        for k in range(nsamp):
            unpack_upper(ps[k], pf)
            _store_output(xs, pf, k, r_out, b_out, prr_out, psi_out)
        return
    dx = sc.dx
    u = sc.u
    xp = sc.x
    npred = sc.n
    last = nsamp - 1
    psi_out[last] = psi_filt[last]
    ph_out[last] = phs[last]
    unpack_upper(ps[last], sc.p_smoothed[last % 2])
    _store_output(xs, sc.p_smoothed[last % 2], last, r_out, b_out, prr_out, psi_out)
    for k in range(last - 1, k0 - 1, -1):
        pk = sc.p_smoothed[k % 2]  # this sample's smoothed covariance, written below
        pnext = sc.p_smoothed[(k + 1) % 2]  # the sample after's, smoothed
        dt = t[k + 1] - t[k]
        if not (dt > 0.0):
            for i in range(6):
                xs[k, i] = xs[k + 1, i]
                for j in range(6):
                    pk[i, j] = pnext[i, j]
            psi_out[k] = psi_out[k + 1]
            ph_out[k] = ph_out[k + 1]
            _store_output(xs, pk, k, r_out, b_out, prr_out, psi_out)
            continue
        r = xs[k, :3]
        # pf = P_filtered + c r r^T; pa starts as a copy and becomes the predicted covariance
        c = _unpack_along_r(ps[k], r, pf, pa, sc.c_scale)
        for i in range(6):
            xp[i] = xs[k, i]
        npred[0], npred[1], npred[2] = 1.0, 0.0, 0.0
        for i in range(3):
            u[i] = gyro[k + 1, i] - xs[k, 3 + i]
        predict(xp[0:3], npred, pa, u, dt, p, sc.rot, sc.phi_rb, sc.jr, tmp)
        rp = xp[0:3]
        if flags[k + 1] & F_GYRO_BAD:
            open_for_unknown_rotation(rp, pa, u, dt, p)
        # pa = predicted covariance (+ c along r_pred); tmp = Phi pf
        for i in range(6):
            dx[i] = xs[k + 1, i] - xp[i]
        # D = P_s,k+1 + c rp rp^T - pa, taken before pa is factored in place
        d = sc.diff
        for i in range(6):
            for j in range(6):
                v = pnext[i, j] - pa[i, j]
                if i < 3 and j < 3:
                    v += c * rp[i] * rp[j]
                d[i, j] = v
        _chol_solve6(pa, tmp, gt, sc.inv_diag)  # G^T = pa^-1 Phi pf
        # x_s = x_f + G dx (G dx = dx^T G^T, the rows of G^T weighted by dx)
        row = sc.row
        _weighted_rows(dx[0], dx[1], dx[2], dx[3], dx[4], dx[5], gt, row)
        for i in range(6):
            xs[k, i] += row[i]
        # P_s = pf + G D G^T: tmp = G D (row i: D's rows weighted by G^T's column i), then the
        # upper triangle of tmp G^T (symmetric), mirrored
        for i in range(6):
            _weighted_rows(gt[0, i], gt[1, i], gt[2, i], gt[3, i], gt[4, i], gt[5, i], d, tmp[i])
        for i in range(6):
            _weighted_rows(tmp[i, 0], tmp[i, 1], tmp[i, 2], tmp[i, 3], tmp[i, 4], tmp[i, 5], gt, row)
            for j in range(i, 6):
                v = pf[i, j] + row[j]
                pk[i, j] = v
                pk[j, i] = v
        project_to_sphere(xs[k, 0:3], pk)
        # heading: scalar RTS on the angle
        g = phs[k] / ph_pred[k + 1] if ph_pred[k + 1] > 0.0 else 0.0
        psi_out[k] = _wrap(psi_filt[k] + g * _wrap(psi_out[k + 1] - psi_pred[k + 1]))
        ph_out[k] = phs[k] + g * g * (ph_out[k + 1] - ph_pred[k + 1])
        _store_output(xs, pk, k, r_out, b_out, prr_out, psi_out)
    for k in range(k0):
        psi_out[k] = math.nan
        ph_out[k] = math.nan
        unpack_upper(ps[k], pf)
        _store_output(xs, pf, k, r_out, b_out, prr_out, psi_out)


def new_work(c_scale: float = 1.0) -> np.recarray:
    """The smoother's scratch (compiled code allocates nothing), with the variance along r scaled."""
    work = new_record(SMOOTH_WORK_DTYPE)
    work.c_scale = c_scale
    return work


def embed_stored(ps: np.ndarray) -> np.ndarray:
    """(N, 21) upper triangles of the 6x6 embeddings T P T^T, T = diag(E, I3), of what `forward`
    stores now (the 5x5 P's upper triangle and the basis): what it stored before."""
    n = ps.shape[0]
    p5 = np.zeros((n, 5, 5))
    iu = np.triu_indices(5)
    p5[:, iu[0], iu[1]] = ps[:, :STORED_BASIS]
    p5[:, iu[1], iu[0]] = ps[:, :STORED_BASIS]
    e = ps[:, STORED_BASIS:].reshape(n, 2, 3)
    t = np.zeros((n, 6, 5))
    t[:, :3, :2] = np.swapaxes(e, 1, 2)
    t[:, 3:, 2:] = np.eye(3)
    p6 = t @ p5 @ np.swapaxes(t, 1, 2)
    iu6 = np.triu_indices(6)
    return p6[:, iu6[0], iu6[1]]
