"""The Rauch-Tung-Striebel smoother: the batch path's backward pass over the stored forward filter.

Dumps are processed after the fact, so every sample may use the whole recording. `smooth` runs
backwards over what `fusion.attitude.forward` stored (the 5x5 P over the tilt on the tangent
plane and the drift, and the plane's basis), recomputing each step's transition and Q exactly
from the filtered state (the filter's own `predict_tangent`), and smooths the heading angle by a
scalar RTS on the heading filter's variances.
"""

from __future__ import annotations

import math

import numpy as np

from fusion.attitude import (
    F_GYRO_BAD,
    STORED_BASIS,
    new_record,
    open_tilt_for_unknown_rotation,
    predict_tangent,
    rebase_tangent,
    tilt_rr,
)
from fusion.jit import jit

# Scratch of the smoother's step
SMOOTH_WORK_DTYPE = np.dtype(
    [
        ("rot", "f8", (3, 3)),
        ("jr", "f8", (3, 3)),
        ("a_tb", "f8", (2, 3)),  # A = E'^T Phi_rb (`predict_tangent` leaves it here)
        ("g_tb", "f8", (2, 3)),
        ("x", "f8", (6,)),  # the smoothed state of sample k, before and after `rebase_tangent`
        ("e", "f8", (2, 3)),  # its basis: the filtered one, then turned onto the smoothed r
        ("tilt_moved", "f8"),
        ("xp", "f8", (6,)),  # the prediction of k + 1 from the filtered k
        ("ep", "f8", (2, 3)),  # its basis (the filtered basis of k transported)
        ("n", "f8", (3,)),
        ("phi_p", "f8", (5, 5)),  # Phi P_filtered, then G D
        ("p_filt", "f8", (5, 5)),
        ("p_pred", "f8", (5, 5)),
        ("gain_t", "f8", (5, 5)),  # G^T = p_pred^-1 Phi p_filt
        ("diff", "f8", (5, 5)),  # D = P_s,k+1 (in the predicted basis) - p_pred
        ("dx", "f8", (5,)),
        ("u", "f8", (3,)),
        ("inv_diag", "f8", (5,)),  # reciprocals of the Cholesky factor's diagonal
        ("row", "f8", (5,)),  # G dx, or one row of G D G^T
        ("p_smoothed", "f8", (2, 5, 5)),  # smoothed P of samples k and k + 1, by turns (k % 2)
        ("e_smoothed", "f8", (2, 2, 3)),  # and the bases they are expressed in
    ]
)


@jit(inline=True)
def _chol_solve5(a, bmat, out, inv):
    """out = a^-1 bmat for symmetric positive definite 5x5 a (a is overwritten by its factor).

    inv (5,) takes the reciprocals of the factor's diagonal: one division per row, not per element.
    """
    for j in range(5):
        s = a[j, j]
        for q in range(j):
            s -= a[j, q] * a[j, q]
        if s <= 0.0:
            s = 1e-300
        d = math.sqrt(s)
        a[j, j] = d
        rd = 1.0 / d
        inv[j] = rd
        for i in range(j + 1, 5):
            s2 = a[i, j]
            for q in range(j):
                s2 -= a[i, q] * a[j, q]
            a[i, j] = s2 * rd
    # both substitutions row by row for the five right-hand sides together: five independent sums
    # in registers instead of one column's chain after another
    for i in range(5):
        s0, s1, s2, s3, s4 = bmat[i, 0], bmat[i, 1], bmat[i, 2], bmat[i, 3], bmat[i, 4]
        for q in range(i):
            s0, s1, s2, s3, s4 = _minus_scaled_row(s0, s1, s2, s3, s4, a[i, q], out, q)
        _store_row(out, i, s0, s1, s2, s3, s4, inv[i])
    for i in range(4, -1, -1):
        s0, s1, s2, s3, s4 = out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4]
        for q in range(i + 1, 5):
            s0, s1, s2, s3, s4 = _minus_scaled_row(s0, s1, s2, s3, s4, a[q, i], out, q)
        _store_row(out, i, s0, s1, s2, s3, s4, inv[i])


@jit(inline=True)
def _minus_scaled_row(s0, s1, s2, s3, s4, f, out, q):
    """(s0 - f out[q, 0], ..., s4 - f out[q, 4]): one term of five substitution sums."""
    return s0 - f * out[q, 0], s1 - f * out[q, 1], s2 - f * out[q, 2], s3 - f * out[q, 3], s4 - f * out[q, 4]


@jit(inline=True)
def _store_row(out, i, s0, s1, s2, s3, s4, scale):
    out[i, 0] = s0 * scale
    out[i, 1] = s1 * scale
    out[i, 2] = s2 * scale
    out[i, 3] = s3 * scale
    out[i, 4] = s4 * scale


@jit(inline=True)
def _weighted_rows(w, rows, out):
    """out[j] = w[0] rows[0, j] + ... + w[4] rows[4, j]: w^T rows, for (5,) w and (5, 5) rows."""
    for j in range(5):
        out[j] = w[0] * rows[0, j] + w[1] * rows[1, j] + w[2] * rows[2, j] + w[3] * rows[3, j] + w[4] * rows[4, j]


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
def _unpack_stored(packed, pf, pa, e):
    """pf and pa = the filtered 5x5 P (its upper triangle, row by row, the first 15 of `packed` as
    `forward` stores it); e (2, 3) = the basis of its tangent plane (the rest of `packed`)."""
    m = 0
    for i in range(5):
        for j in range(i, 5):
            v = packed[m]
            pf[i, j] = v
            pa[i, j] = v
            pf[j, i] = v
            pa[j, i] = v
            m += 1
    for i in range(2):
        for j in range(3):
            e[i, j] = packed[STORED_BASIS + 3 * i + j]


@jit(inline=True)
def _store_output(xs, e, pk, k, r_out, b_out, prr_out, psi_out):
    """Sample k's outputs, written while it is in cache: r (NaN where the filter never
    initialised it: all zero), the drift, the covariance of r (E P_tt E^T, the 6-state form's
    block of r), and a NaN heading where r is NaN."""
    unset = xs[k, 0] == 0.0 and xs[k, 1] == 0.0 and xs[k, 2] == 0.0
    for i in range(3):
        r_out[k, i] = math.nan if unset else xs[k, i]
        b_out[k, i] = xs[k, 3 + i]
        for j in range(i, 3):
            v = tilt_rr(e, pk, i, j)
            prr_out[k, i, j] = v
            prr_out[k, j, i] = v
    if unset:
        psi_out[k] = math.nan


@jit(inline=True)
def _phi_times(at, pf, out):
    """out = Phi pf, Phi = [[I2, A], [0, I3]] (`predict_tangent`'s transition, A in at): rows 0-1
    pf[0:2] + A pf[2:5], rows 2-4 pf[2:5]."""
    for j in range(5):
        for i in range(2):
            out[i, j] = pf[i, j] + (at[i, 0] * pf[2, j] + at[i, 1] * pf[3, j] + at[i, 2] * pf[4, j])
        for i in range(2, 5):
            out[i, j] = pf[i, j]


@jit(inline=True)
def _gain_times(gt, d, out):
    """out = G D from G^T (gt): row i is D's rows weighted by G^T's column i."""
    for i in range(5):
        for j in range(5):
            out[i, j] = (
                gt[0, i] * d[0, j] + gt[1, i] * d[1, j] + gt[2, i] * d[2, j] + gt[3, i] * d[3, j] + gt[4, i] * d[4, j]
            )


@jit(inline=True)
def _difference_in_predicted_basis(xs, k, xp, ep, es, pnext, pa, dx, d):
    """dx = x_s,k+1 - x_pred and D = P_s,k+1 - P_pred, both in the predicted basis ep.

    The smoothed r of k + 1 is off the predicted r, on a tangent plane of its own (basis es): its
    coordinates in the filter's chart about the prediction, r_s = unit(r_p + Ep dtheta), are
    dtheta = Ep^T r_s / (r_p . r_s) (what the 6-state smoother's gain did with the difference's
    part along r_p), and P_s,k+1 is carried to ep by the 2x2 of
    the two bases' dot products, R = Ep^T Es (P_tt -> R P_tt R^T, P_tb -> R P_tb): the tangent
    block of what the 6-state smoother's difference of the 6x6 embeddings was.
    """
    rs0 = xs[k + 1, 0]
    rs1 = xs[k + 1, 1]
    rs2 = xs[k + 1, 2]
    h = 1.0 / (xp[0] * rs0 + xp[1] * rs1 + xp[2] * rs2)
    dx[0] = (ep[0, 0] * rs0 + ep[0, 1] * rs1 + ep[0, 2] * rs2) * h
    dx[1] = (ep[1, 0] * rs0 + ep[1, 1] * rs1 + ep[1, 2] * rs2) * h
    for m in range(3):
        dx[2 + m] = xs[k + 1, 3 + m] - xp[3 + m]
    r00 = ep[0, 0] * es[0, 0] + ep[0, 1] * es[0, 1] + ep[0, 2] * es[0, 2]
    r01 = ep[0, 0] * es[1, 0] + ep[0, 1] * es[1, 1] + ep[0, 2] * es[1, 2]
    r10 = ep[1, 0] * es[0, 0] + ep[1, 1] * es[0, 1] + ep[1, 2] * es[0, 2]
    r11 = ep[1, 0] * es[1, 0] + ep[1, 1] * es[1, 1] + ep[1, 2] * es[1, 2]
    t00 = r00 * pnext[0, 0] + r01 * pnext[1, 0]
    t01 = r00 * pnext[0, 1] + r01 * pnext[1, 1]
    t10 = r10 * pnext[0, 0] + r11 * pnext[1, 0]
    t11 = r10 * pnext[0, 1] + r11 * pnext[1, 1]
    d[0, 0] = (t00 * r00 + t01 * r01) - pa[0, 0]
    v = (t00 * r10 + t01 * r11) - pa[0, 1]
    d[0, 1] = v
    d[1, 0] = v
    d[1, 1] = (t10 * r10 + t11 * r11) - pa[1, 1]
    for j in range(2, 5):
        v0 = (r00 * pnext[0, j] + r01 * pnext[1, j]) - pa[0, j]
        v1 = (r10 * pnext[0, j] + r11 * pnext[1, j]) - pa[1, j]
        d[0, j] = v0
        d[j, 0] = v0
        d[1, j] = v1
        d[j, 1] = v1
        for i in range(2, 5):
            d[i, j] = pnext[i, j] - pa[i, j]


@jit
def smooth(
    t, gyro, prm, xs, ps, psi_filt, phs, psi_pred, ph_pred, psi_out, ph_out, flags, scratch, r_out, b_out, prr_out
):
    """Rauch-Tung-Striebel pass over the forward results (`fusion.attitude.forward`), in place on xs.

    ps: per sample the filtered 5x5 P's upper triangle (15) and the basis of its tangent plane (6),
    read only; the smoothed P of the sample after, and its basis, are kept in scratch, since only
    its block of r is an output. scratch: a SMOOTH_WORK_DTYPE record (compiled code allocates
    nothing). r_out, b_out (N,3) and prr_out (N,3,3) take each sample's up vector, drift and
    covariance of r as soon as it is smoothed (`_store_output`).

    On the tangent plane, as the filter: from the filtered k, the filter's own time update
    (`predict_tangent`: the basis transported with r, Phi = [[I2, A], [0, I3]]), the difference to
    the smoothed k + 1 in the predicted basis (`_difference_in_predicted_basis`), the gain
    G = P_f Phi^T P_pred^-1 by a 5x5 Cholesky solve, x_s = x_f (+) G dx (r moved by E dtheta and
    made unit, the basis turned onto it by `rebase_tangent`, P_s with it), P_s = P_f + G D G^T.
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
    ef = sc.e
    if k0 >= nsamp:
        for k in range(nsamp):
            _unpack_stored(ps[k], pf, pa, ef)
            _store_output(xs, ef, pf, k, r_out, b_out, prr_out, psi_out)
        return
    dx = sc.dx
    u = sc.u
    xp = sc.xp
    ep = sc.ep
    xk = sc.x
    npred = sc.n
    row = sc.row
    d = sc.diff
    last = nsamp - 1
    psi_out[last] = psi_filt[last]
    ph_out[last] = phs[last]
    _unpack_stored(ps[last], sc.p_smoothed[last % 2], pa, sc.e_smoothed[last % 2])
    _store_output(xs, sc.e_smoothed[last % 2], sc.p_smoothed[last % 2], last, r_out, b_out, prr_out, psi_out)
    for k in range(last - 1, k0 - 1, -1):
        pk = sc.p_smoothed[k % 2]  # this sample's smoothed covariance, written below
        ek = sc.e_smoothed[k % 2]  # and its basis
        pnext = sc.p_smoothed[(k + 1) % 2]  # the sample after's, smoothed
        enext = sc.e_smoothed[(k + 1) % 2]
        dt = t[k + 1] - t[k]
        if not (dt > 0.0):
            for i in range(6):
                xs[k, i] = xs[k + 1, i]
            for i in range(5):
                for j in range(5):
                    pk[i, j] = pnext[i, j]
            for i in range(2):
                for j in range(3):
                    ek[i, j] = enext[i, j]
            psi_out[k] = psi_out[k + 1]
            ph_out[k] = ph_out[k + 1]
            _store_output(xs, ek, pk, k, r_out, b_out, prr_out, psi_out)
            continue
        # pf = P_filtered (basis ef); pa starts as a copy and becomes the predicted covariance
        _unpack_stored(ps[k], pf, pa, ef)  # of sample k
        for i in range(6):
            xp[i] = xs[k, i]
        for i in range(2):
            for j in range(3):
                ep[i, j] = ef[i, j]
        npred[0], npred[1], npred[2] = 1.0, 0.0, 0.0
        for i in range(3):
            u[i] = gyro[k + 1, i] - xs[k, 3 + i]
        predict_tangent(xp[0:3], ep, npred, pa, u, dt, p, sc)  # eqs. (9)-(12)
        if flags[k + 1] & F_GYRO_BAD:
            open_tilt_for_unknown_rotation(pa, u, dt, p)
        _phi_times(sc.a_tb, pf, tmp)  # tmp = Phi pf
        _difference_in_predicted_basis(xs, k, xp, ep, enext, pnext, pa, dx, d)
        _chol_solve5(pa, tmp, gt, sc.inv_diag)  # G^T = pa^-1 Phi pf
        # x_s = x_f (+) G dx (G dx = dx^T G^T, the rows of G^T weighted by dx): r moved on the
        # filtered tangent plane
        _weighted_rows(dx, gt, row)
        for i in range(3):
            xk[i] = xs[k, i] + (ef[0, i] * row[0] + ef[1, i] * row[1])
            xk[3 + i] = xs[k, 3 + i] + row[2 + i]
        # P_s = pf + G D G^T: tmp = G D, then the upper triangle of tmp G^T (symmetric), mirrored
        _gain_times(gt, d, tmp)  # tmp = G D
        for i in range(5):
            _weighted_rows(tmp[i], gt, row)
            for j in range(i, 5):
                v = pf[i, j] + row[j]
                pk[i, j] = v
                pk[j, i] = v
        # r made unit, the basis turned onto its tangent plane and P_s expressed there
        rebase_tangent(sc, pk)
        for i in range(6):
            xs[k, i] = xk[i]
        for i in range(2):
            for j in range(3):
                ek[i, j] = ef[i, j]
        # heading: scalar RTS on the angle
        g = phs[k] / ph_pred[k + 1] if ph_pred[k + 1] > 0.0 else 0.0
        psi_out[k] = _wrap(psi_filt[k] + g * _wrap(psi_out[k + 1] - psi_pred[k + 1]))
        ph_out[k] = phs[k] + g * g * (ph_out[k + 1] - ph_pred[k + 1])
        _store_output(xs, ek, pk, k, r_out, b_out, prr_out, psi_out)
    for k in range(k0):
        psi_out[k] = math.nan
        ph_out[k] = math.nan
        _unpack_stored(ps[k], pf, pa, ef)
        _store_output(xs, ef, pf, k, r_out, b_out, prr_out, psi_out)


def new_work() -> np.recarray:
    """The smoother's scratch (compiled code allocates nothing)."""
    return new_record(SMOOTH_WORK_DTYPE)
