"""Known-answer calibration sessions: a board with a chosen J/E turned through the cube procedure.

The generator is exact kinematics (scipy rotations), so each fit's answer is known to the noise.
Body-to-world rotation R: world Z is up, a resting accelerometer reads R^T (0, 0, g).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.spatial.transform import Rotation as R

G = 9.80665

UP = {
    "x_up": [1, 0, 0], "x_down": [-1, 0, 0], "y_up": [0, 1, 0],
    "y_down": [0, -1, 0], "z_up": [0, 0, 1], "z_down": [0, 0, -1],
}  # fmt: skip


def face_rotation(face: str, tilt_deg: float = 0.0, tilt_axis=(1.0, 0.0, 0.0)) -> R:
    """Body-to-world rotation putting the face's body axis up (optionally tilted)."""
    up = np.array(UP[face], dtype=float)
    rot, _ = R.align_vectors([[0, 0, 1]], [up])
    if tilt_deg:
        rot = R.from_rotvec(np.radians(tilt_deg) * np.asarray(tilt_axis) / np.linalg.norm(tilt_axis)) * rot
    return rot


@dataclass
class Session:
    t_s: np.ndarray
    acc_true: np.ndarray
    gyro_true: np.ndarray
    acc: np.ndarray  # nominal (uncalibrated) readings
    gyro: np.ndarray
    acc_x2: np.ndarray
    mag: np.ndarray
    mag_true: np.ndarray
    J_acc: np.ndarray
    E_acc: np.ndarray
    J_gyro: np.ndarray
    bias_gyro: np.ndarray
    g_sens: np.ndarray  # gyro rate error per specific force, rad/s per m/s^2
    x2_p: np.ndarray
    x2_b: float
    soft_iron: np.ndarray  # maps the true field to the distorted one (soft iron x misalignment)
    hard_iron: np.ndarray


def make_session(
    rng: np.random.Generator,
    *,
    rate_hz: float = 20.0,
    face_s: float = 6.0,
    move_s: float = 2.0,
    turn_s: float = 4.0,
    acc_noise: float = 0.004,
    gyro_noise: float = np.radians(0.05),
    misalign: float = 0.02,
    tilts: dict[str, float] | None = None,
    moving_face: str | None = None,
    with_turns: bool = True,
    g_sens_dps_per_g: float = 0.0,
    turns_on_z_up: bool = False,
    mag_misalign_deg: float = 0.0,
) -> Session:
    """Six faces, then a 360 deg turn about each axis on its _up face (or all from z_up), random J/E."""
    tilts = tilts or {}
    J = np.eye(3) + rng.uniform(-misalign, misalign, (3, 3))
    E = rng.uniform(-0.3, 0.3, 3)
    Jg = np.eye(3) + rng.uniform(-misalign, misalign, (3, 3))
    bg = np.radians(rng.uniform(-1.0, 1.0, 3))
    Gs = np.radians(rng.uniform(-g_sens_dps_per_g, g_sens_dps_per_g, (3, 3))) / G
    p = np.array([1.0 + rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02)])
    b2 = float(rng.uniform(-0.2, 0.2))
    A = np.eye(3) + rng.uniform(-0.1, 0.1, (3, 3))
    soft = (A + A.T) / 2
    if mag_misalign_deg:  # the magnetometer's own axes turned against the body
        soft = soft @ R.from_rotvec(np.radians(mag_misalign_deg) * np.array([0.6, -0.8, 0.0])).as_matrix()
    hard = rng.uniform(-20, 20, 3)
    dt = 1.0 / rate_hz

    rots: list[R] = []
    rates: list[np.ndarray] = []

    def hold(rot: R, seconds: float, shaky: bool = False) -> None:
        n = int(round(seconds * rate_hz))
        for i in range(n):
            if shaky:
                wob = 0.25 * np.sin(2 * np.pi * 1.3 * i * dt) * np.array([1.0, 0.5, 0.0])
                rots.append(
                    rot * R.from_rotvec(np.radians(3.0) * np.sin(2 * np.pi * 0.7 * i * dt) * np.array([0, 1.0, 0]))
                )
                rates.append(wob)
            else:
                rots.append(rot)
                rates.append(np.zeros(3))

    def move(rot: R, rotvec_body: np.ndarray, seconds: float) -> R:
        n = int(round(seconds * rate_hz))
        for i in range(1, n + 1):
            s = 0.5 - 0.5 * np.cos(np.pi * i / n)
            ds = 0.5 * np.pi / (n * dt) * np.sin(np.pi * i / n)
            rots.append(rot * R.from_rotvec(s * rotvec_body))
            rates.append(ds * rotvec_body)
        return rot * R.from_rotvec(rotvec_body)

    faces = ["z_up", "z_down", "x_up", "x_down", "y_up", "y_down"]
    cur = face_rotation("z_up")
    hold(cur, 3.0)
    for f in faces:
        target = face_rotation(f, tilts.get(f, 0.0), tilt_axis=(1.0, 1.0, 0.0))
        rv = (cur.inv() * target).as_rotvec()
        cur = move(cur, rv, move_s) if np.linalg.norm(rv) > 1e-9 else cur
        hold(cur, face_s, shaky=(f == moving_face))
    if with_turns:
        for axis, face in ((0, "x_up"), (1, "y_up"), (2, "z_up")):
            target = face_rotation("z_up" if turns_on_z_up else face)  # X, Y turns then about a horizontal axis
            rv = (cur.inv() * target).as_rotvec()
            if np.linalg.norm(rv) > 1e-9:
                cur = move(cur, rv, move_s)
            hold(cur, 3.0)
            e = np.zeros(3)
            e[axis] = -2 * np.pi  # clockwise seen from above
            cur = move(cur, e, turn_s)
            hold(cur, 3.0)
    n = len(rots)
    t = np.arange(n) * dt
    quats = R.from_quat(np.array([r.as_quat() for r in rots]))
    acc_true = quats.inv().apply([0.0, 0.0, G])
    gyro_true = np.array(rates)
    earth = np.array([20.0, 0.0, -45.0])  # uT, world frame (north, -, down-ish)
    mag_true = quats.inv().apply(earth)
    acc = np.linalg.solve(J, (acc_true - E).T).T + rng.normal(0, acc_noise, (n, 3))
    gyro = np.linalg.solve(Jg, gyro_true.T).T + bg + acc_true @ Gs.T + rng.normal(0, gyro_noise, (n, 3))
    x2 = acc_true @ p + b2 + rng.normal(0, acc_noise, n)
    mag = mag_true @ soft.T + hard + rng.normal(0, 0.2, (n, 3))
    return Session(t, acc_true, gyro_true, acc, gyro, x2, mag, mag_true, J, E, Jg, bg, Gs, p, b2, soft, hard)


@pytest.fixture
def session_factory():
    return make_session


@pytest.fixture(scope="module")
def road_calibration():
    """The simulated board calibrated on its own cube session (seed 3), for the stress-scenario slices."""
    import simulator
    from fusion.calibration import calibrate_segments

    res = calibrate_segments(simulator.simulate("calibration-cube", seed=3, duration_scale=0.3).segments)
    assert res.ok, res.verdict()
    return res.calibration
