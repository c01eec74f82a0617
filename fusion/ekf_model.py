"""Process model of the paper's attitude EKF, eqs. (5)-(12), with the brief's corrections.

State (eq. 7): x = [r13 r23 r33 dwx dwy dwz]: r is the third column of R (eq. 4), the up
direction in body axes (N-W-T geographic frame, body X forward, Y left, Z up), dw the gyro drift.

Kinematics (eqs. 5-6): dR/dt = Omega(w) R with Omega(w) = -[w x], so for the third column
    dr/dt = -(w - dw) x r = r x (w - dw).
Continuous Jacobian (eq. 10) A = [[dF/dr, dF/ddw], [0, 0]] with
    dF/dr  = -[u x] = Omega(u), u = w - dw        # eq. (11), corrected: element (1,3) is -(wy - dwy)
    dF/ddw = -[r x]                               # eq. (12), corrected: third row (-r23, r13, 0), sign of -[r x]
Eq. (9) is nonlinear; r is propagated exactly: r_k+1 = Exp(-u dt) r_k (a rotation, so |r| = 1), and
the discrete transition is its exact Jacobian
    Phi_rr = Exp(-u dt),   Phi_rb = -Exp(-u dt) [r_k x] Jr(-u dt) dt
(Jr the right Jacobian of SO(3)). Every function here runs compiled (fusion.jit) and writes
into caller-provided arrays so the filter loop allocates nothing.
"""

from __future__ import annotations

import math

import numpy as np

from fusion.jit import jit


@jit
def rotation_exp(p0, p1, p2, out):
    """out = Exp(p): the rotation matrix of rotation vector p (Rodrigues)."""
    th2 = p0 * p0 + p1 * p1 + p2 * p2
    if th2 < 1e-12:
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    out[0, 0] = 1.0 - b * (p1 * p1 + p2 * p2)
    out[1, 1] = 1.0 - b * (p0 * p0 + p2 * p2)
    out[2, 2] = 1.0 - b * (p0 * p0 + p1 * p1)
    out[0, 1] = -a * p2 + b * p0 * p1
    out[1, 0] = a * p2 + b * p0 * p1
    out[0, 2] = a * p1 + b * p0 * p2
    out[2, 0] = -a * p1 + b * p0 * p2
    out[1, 2] = -a * p0 + b * p1 * p2
    out[2, 1] = a * p0 + b * p1 * p2


@jit
def right_jacobian(p0, p1, p2, out):
    """out = Jr(p) = I - (1 - cos t)/t^2 [p x] + (t - sin t)/t^3 [p x]^2."""
    th2 = p0 * p0 + p1 * p1 + p2 * p2
    if th2 < 1e-10:
        c1 = 0.5 - th2 / 24.0
        c2 = 1.0 / 6.0 - th2 / 120.0
    else:
        th = math.sqrt(th2)
        c1 = (1.0 - math.cos(th)) / th2
        c2 = (th - math.sin(th)) / (th2 * th)
    # [p x]^2 = p p^T - th2 I
    out[0, 0] = 1.0 + c2 * (p0 * p0 - th2)
    out[1, 1] = 1.0 + c2 * (p1 * p1 - th2)
    out[2, 2] = 1.0 + c2 * (p2 * p2 - th2)
    out[0, 1] = c1 * p2 + c2 * p0 * p1
    out[1, 0] = -c1 * p2 + c2 * p0 * p1
    out[0, 2] = -c1 * p1 + c2 * p0 * p2
    out[2, 0] = c1 * p1 + c2 * p0 * p2
    out[1, 2] = c1 * p0 + c2 * p1 * p2
    out[2, 1] = -c1 * p0 + c2 * p1 * p2


# Below this squared angle (rad^2; a step turning 0.14 rad) the rotation's coefficients are their
# Taylor series in th2, to the th2^5 term: the first term left out is below 1e-19 there, under
# half an ulp of every coefficient. No square root, sine, cosine or division on the filter's
# dependent chain, and no cancellation: (th - sin th) / th^3 from sin lost about log10(1/th2)
# digits (5 at th = 3 mrad, a gyro of 0.3 rad/s at 100 Hz).
SERIES_TH2_MAX = 0.02
# coefficients of th2^0..th2^5 in sin(t)/t (S), (1 - cos t)/t^2 (V), (t - sin t)/t^3 (R), cos(t/2) (C)
# and sin(t/2)/t (H); numba reads module constants at compile time
S0, S1, S2, S3, S4, S5 = 1.0, -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0, -1.0 / 39916800.0
V0, V1, V2, V3, V4, V5 = 0.5, -1.0 / 24.0, 1.0 / 720.0, -1.0 / 40320.0, 1.0 / 3628800.0, -1.0 / 479001600.0
R0, R1, R2 = 1.0 / 6.0, -1.0 / 120.0, 1.0 / 5040.0
R3, R4, R5 = -1.0 / 362880.0, 1.0 / 39916800.0, -1.0 / 6227020800.0
C0, C1, C2, C3, C4, C5 = 1.0, -1.0 / 8.0, 1.0 / 384.0, -1.0 / 46080.0, 1.0 / 10321920.0, -1.0 / 3715891200.0
H0, H1, H2 = 0.5, -1.0 / 48.0, 1.0 / 3840.0
H3, H4, H5 = -1.0 / 645120.0, 1.0 / 185794560.0, -1.0 / 81749606400.0


@jit(inline=True)
def sinc_series(x):
    """sin(t)/t for t^2 = x <= SERIES_TH2_MAX (Horner)."""
    return S0 + x * (S1 + x * (S2 + x * (S3 + x * (S4 + x * S5))))


@jit(inline=True)
def versine_series(x):
    """(1 - cos t)/t^2 for t^2 = x <= SERIES_TH2_MAX (Horner)."""
    return V0 + x * (V1 + x * (V2 + x * (V3 + x * (V4 + x * V5))))


# A squared norm within this of 1 (a vector a rotation, a small correction or a projection has just
# moved off the unit sphere by rounding or by little) is brought back by one Newton step for
# 1/sqrt: its error 3/8 e^2 is below 4e-19 there, under an ulp, with no sqrt and no division
UNIT_NEWTON_MAX = 1e-9


@jit(inline=True)
def unit_factor(norm2):
    """1/sqrt(norm2), the factor that makes a vector of squared norm norm2 unit: one Newton step from
    1 when norm2 is within UNIT_NEWTON_MAX of 1 (no sqrt or division on the filter's chain)."""
    e = norm2 - 1.0
    if -UNIT_NEWTON_MAX <= e <= UNIT_NEWTON_MAX:
        return 1.0 - 0.5 * e
    return 1.0 / math.sqrt(norm2)


# After a measurement update moves r by dtheta on its tangent plane, |r|^2 = 1 + |dtheta|^2: within this
# of 1 (dtheta up to 10 mrad) 1/sqrt is its series to the e^4 term (the first left out, 63/256 e^5, is
# below 3e-21 there), evaluated in Estrin's form: a shorter chain than a square root and a division
UNIT_SERIES_MAX = 1e-4


@jit(inline=True)
def unit_factor_near(norm2):
    """1/sqrt(norm2) for a norm2 near 1 but not within UNIT_NEWTON_MAX (r after an update): its
    series within UNIT_SERIES_MAX of 1, else one square root and a division."""
    e = norm2 - 1.0
    if -UNIT_SERIES_MAX <= e <= UNIT_SERIES_MAX:
        e2 = e * e
        return (1.0 - 0.5 * e) + e2 * ((0.375 - 0.3125 * e) + e2 * 0.2734375)
    return 1.0 / math.sqrt(norm2)


@jit(inline=True)
def half_turn_factor(h, c):
    """1 / (1 + c) for the smallest rotation taking a unit vector m to a unit vector r, c = m.r, whose
    components off m have squared norm h (c = sqrt(1 - h)): below UNIT_SERIES_MAX its series in h,
    (1 - sqrt(1 - h)) / h to h^3 (the first term left out, 7/256 h^4, is below 3e-18), no division."""
    if h <= UNIT_SERIES_MAX:
        h2 = h * h
        return (0.5 + 0.125 * h) + h2 * (0.0625 + 0.0390625 * h)
    return 1.0 / (1.0 + c)


@jit(inline=True)
def rotation_and_jacobian(p0, p1, p2, rot, jr):
    """rot = Exp(p) and jr = Jr(p): from their coefficients' series for small angles, else from one
    half-angle sine and cosine.

    Returns (cos(t/2), sin(t/2)/t), the quaternion of the same rotation, for callers that need it.
    """
    th2 = p0 * p0 + p1 * p1 + p2 * p2
    if th2 <= SERIES_TH2_MAX:
        a = sinc_series(th2)
        b = versine_series(th2)
        c2 = R0 + th2 * (R1 + th2 * (R2 + th2 * (R3 + th2 * (R4 + th2 * R5))))
        ch = C0 + th2 * (C1 + th2 * (C2 + th2 * (C3 + th2 * (C4 + th2 * C5))))
        sh_t = H0 + th2 * (H1 + th2 * (H2 + th2 * (H3 + th2 * (H4 + th2 * H5))))
    else:
        th = math.sqrt(th2)
        sh = math.sin(0.5 * th)
        ch = math.cos(0.5 * th)
        s = 2.0 * sh * ch
        a = s / th
        b = 2.0 * sh * sh / th2
        c2 = (th - s) / (th2 * th)
        sh_t = sh / th
    rot[0, 0] = 1.0 - b * (p1 * p1 + p2 * p2)
    rot[1, 1] = 1.0 - b * (p0 * p0 + p2 * p2)
    rot[2, 2] = 1.0 - b * (p0 * p0 + p1 * p1)
    rot[0, 1] = -a * p2 + b * p0 * p1
    rot[1, 0] = a * p2 + b * p0 * p1
    rot[0, 2] = a * p1 + b * p0 * p2
    rot[2, 0] = -a * p1 + b * p0 * p2
    rot[1, 2] = -a * p0 + b * p1 * p2
    rot[2, 1] = a * p0 + b * p1 * p2
    c1 = b
    jr[0, 0] = 1.0 + c2 * (p0 * p0 - th2)
    jr[1, 1] = 1.0 + c2 * (p1 * p1 - th2)
    jr[2, 2] = 1.0 + c2 * (p2 * p2 - th2)
    jr[0, 1] = c1 * p2 + c2 * p0 * p1
    jr[1, 0] = -c1 * p2 + c2 * p0 * p1
    jr[0, 2] = -c1 * p1 + c2 * p0 * p2
    jr[2, 0] = c1 * p1 + c2 * p0 * p2
    jr[1, 2] = c1 * p0 + c2 * p1 * p2
    jr[2, 1] = -c1 * p0 + c2 * p1 * p2
    return ch, sh_t


@jit(inline=True)
def transition(r, u, dt, rot, phi_rb, jr):
    """Discrete transition over dt at rate u = w - dw: fills rot = Phi_rr and phi_rb (eq. 9 discretised).

    Returns the half-angle terms of the rotation (see rotation_and_jacobian).
    """
    p0 = -u[0] * dt
    p1 = -u[1] * dt
    p2 = -u[2] * dt
    ch, sh_t = rotation_and_jacobian(p0, p1, p2, rot, jr)
    # m = [r x] Jr
    for j in range(3):
        m0 = -r[2] * jr[1, j] + r[1] * jr[2, j]
        m1 = r[2] * jr[0, j] - r[0] * jr[2, j]
        m2 = -r[1] * jr[0, j] + r[0] * jr[1, j]
        for i in range(3):
            phi_rb[i, j] = -dt * (rot[i, 0] * m0 + rot[i, 1] * m1 + rot[i, 2] * m2)
    return ch, sh_t


def continuous_model(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """dx/dt of eq. (9): [r x (w - dw), 0]."""
    r, dw = np.asarray(x[:3], float), np.asarray(x[3:], float)
    return np.concatenate([np.cross(r, np.asarray(w, float) - dw), np.zeros(3)])


def continuous_jacobian(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """A of eq. (10) with the corrected blocks (11) and (12)."""
    r, dw = np.asarray(x[:3], float), np.asarray(x[3:], float)
    u = np.asarray(w, float) - dw
    omega_u = np.array([[0.0, u[2], -u[1]], [-u[2], 0.0, u[0]], [u[1], -u[0], 0.0]])  # eq. (11), corrected
    omega_r = np.array([[0.0, r[2], -r[1]], [-r[2], 0.0, r[0]], [r[1], -r[0], 0.0]])  # eq. (12), corrected: -[r x]
    a = np.zeros((6, 6))
    a[:3, :3] = omega_u
    a[:3, 3:] = omega_r
    return a


def propagate(x: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """x after dt at constant measured rate w: r rotated exactly, drift unchanged."""
    x = np.asarray(x, float)
    rot = np.empty((3, 3))
    u = np.asarray(w, float) - x[3:]
    rotation_exp(-u[0] * dt, -u[1] * dt, -u[2] * dt, rot)
    return np.concatenate([rot @ x[:3], x[3:]])


def discrete_jacobian(x: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """The 6x6 Phi the filter uses for `propagate`."""
    x = np.asarray(x, float)
    rot, phi_rb, jr = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    transition(x[:3].copy(), np.asarray(w, float) - x[3:], float(dt), rot, phi_rb, jr)
    phi = np.eye(6)
    phi[:3, :3] = rot
    phi[:3, 3:] = phi_rb
    return phi
