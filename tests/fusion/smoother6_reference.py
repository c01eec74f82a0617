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
    open_for_unknown_rotation,
    predict,
    project_to_sphere,
    unpack_upper,
)
from fusion.jit import jit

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
