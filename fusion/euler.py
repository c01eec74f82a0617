"""Angle conventions: the paper's inside the filter, people's at the output.

Paper (eq. 4): geographic N-W-T, body X forward / Y left / Z up, R maps geographic to body,
heading-pitch-roll order. Third column r = (-sin theta, sin gamma cos theta, cos gamma cos theta).
Because Y points left, a positive theta is nose DOWN, and psi grows toward west.

People: roll positive right side down (= gamma), pitch positive nose up (= -theta),
heading clockwise from north in 0..360 (= -psi).
"""

from __future__ import annotations

import numpy as np


def paper_angles(r: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(psi, theta, gamma) in radians from r (N,3) and psi (N,)."""
    r = np.asarray(r, float)
    theta = -np.arcsin(np.clip(r[:, 0], -1.0, 1.0))
    gamma = np.arctan2(r[:, 1], r[:, 2])
    return np.asarray(psi, float), theta, gamma


def people_angles_deg(r: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(roll_deg, pitch_deg, heading_deg): right side down, nose up, clockwise from north 0..360."""
    psi, theta, gamma = paper_angles(r, psi)
    return np.rad2deg(gamma), -np.rad2deg(theta), np.mod(-np.rad2deg(psi), 360.0)


def tilt_std_deg(r: np.ndarray, p_rr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """1-sigma of roll and pitch (deg) from the covariance of r, first-order propagation.

    gamma = atan2(r2, r3) has the gradient (0, r3, -r2) / (r2^2 + r3^2) and theta = -asin(r1) the
    gradient (-1 / sqrt(1 - r1^2), 0, 0), so each variance is a quadratic form of two or one
    elements of P_rr, written out (no (N,3) Jacobians and einsum per call: the live path calls
    this for every batch of a few records)."""
    r = np.asarray(r, float)
    r1, r2, r3 = r[:, 0], r[:, 1], r[:, 2]
    den = np.maximum(r2 * r2 + r3 * r3, 1e-12)
    a, b = r3 / den, r2 / den
    var_g = a * a * p_rr[:, 1, 1] - a * b * (p_rr[:, 1, 2] + p_rr[:, 2, 1]) + b * b * p_rr[:, 2, 2]
    var_t = p_rr[:, 0, 0] / np.maximum(1.0 - r1 * r1, 1e-12)
    return np.rad2deg(np.sqrt(np.maximum(var_g, 0.0))), np.rad2deg(np.sqrt(np.maximum(var_t, 0.0)))


def rotation_matrix(psi: np.ndarray, theta: np.ndarray, gamma: np.ndarray) -> np.ndarray:
    """R of eq. (4), geographic (N-W-T) to body, for arrays of angles: (N,3,3)."""
    cp, sp = np.cos(psi), np.sin(psi)
    ct, stt = np.cos(theta), np.sin(theta)
    cg, sg = np.cos(gamma), np.sin(gamma)
    return np.stack(
        [
            np.stack([cp * ct, ct * sp, -stt], -1),
            np.stack([sg * stt * cp - cg * sp, sg * stt * sp + cg * cp, sg * ct], -1),
            np.stack([cg * stt * cp + sg * sp, cg * stt * sp - sg * cp, cg * ct], -1),
        ],
        -2,
    )


def from_people_deg(roll_deg, pitch_deg, heading_deg):
    """(psi, theta, gamma) in radians from people's angles."""
    return -np.deg2rad(heading_deg), -np.deg2rad(pitch_deg), np.deg2rad(roll_deg)


def quat_sensor_to_enu(r: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Unit quaternions [w x y z] rotating body coordinates into East-North-Up (for BROAD-style metrics)."""
    ps, th, ga = paper_angles(r, psi)
    rm = rotation_matrix(ps, th, ga)  # NWU -> body
    nwu_to_enu = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    m = nwu_to_enu @ np.transpose(rm, (0, 2, 1))  # body -> ENU
    return _quat_from_matrix(m)


def _quat_from_matrix(m: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(m).as_quat()  # x y z w
    return np.concatenate([q[:, 3:4], q[:, :3]], axis=1)
