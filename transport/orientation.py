"""The box's faces and attitude in words: which side is up, how far from upright, which face was struck.

Body axes are the board's (docs/fusion.md): X forward, Y left, Z up, mounted so that the box
stands upright with +Z up. The face names follow the axes. The up direction in body axes from
people's roll (right side down +) and pitch (nose up +) is

    r = (sin pitch, cos pitch sin roll, cos pitch cos roll)

(what a resting accelerometer reads, in g), so the angle from upright is acos(r_z).
"""

from __future__ import annotations

import numpy as np

from transport.results import Orientation

FACES = {
    (0, 1): "front (+X)",
    (0, -1): "back (-X)",
    (1, 1): "left (+Y)",
    (1, -1): "right (-Y)",
    (2, 1): "top (+Z)",
    (2, -1): "bottom (-Z)",
}
UPRIGHT = FACES[(2, 1)]
UPSIDE_DOWN = FACES[(2, -1)]


def up_vector(roll_deg, pitch_deg) -> np.ndarray:
    """(N,3) unit up direction in body axes."""
    r = np.deg2rad(np.asarray(roll_deg, float))
    p = np.deg2rad(np.asarray(pitch_deg, float))
    cp = np.cos(p)
    return np.stack([np.sin(p), cp * np.sin(r), cp * np.cos(r)], axis=-1)


def up_between(t_s, t_rec_s: np.ndarray, roll_deg: np.ndarray, pitch_deg: np.ndarray) -> np.ndarray:
    """(N,3) unit up direction at times t_s between attitudes known at t_rec_s: the up vectors
    interpolated and normalised (the direction on the sphere between them, not a line through
    the angles: upside down the roll jumps between +180 and -180 deg, and a line through those
    numbers passes through upright)."""
    u = up_vector(roll_deg, pitch_deg)
    ts = np.atleast_1d(np.asarray(t_s, float))
    v = np.stack([np.interp(ts, t_rec_s, u[:, k]) for k in range(3)], axis=-1)
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9)


def roll_pitch_deg(up) -> tuple[float, float]:
    """Roll and pitch (deg) of one unit up direction in body axes (the inverse of up_vector)."""
    u = np.asarray(up, float)
    return float(np.rad2deg(np.arctan2(u[1], u[2]))), float(np.rad2deg(np.arcsin(np.clip(u[0], -1.0, 1.0))))


def tilt_deg(roll_deg, pitch_deg) -> np.ndarray:
    """Angle between the box's top (+Z) and up, 0..180 deg."""
    r = np.deg2rad(np.asarray(roll_deg, float))
    p = np.deg2rad(np.asarray(pitch_deg, float))
    return np.rad2deg(np.arccos(np.clip(np.cos(p) * np.cos(r), -1.0, 1.0)))


def face_along(direction) -> str:
    """The face whose outward normal is most nearly along `direction` (body axes)."""
    d = np.asarray(direction, float)
    k = int(np.argmax(np.abs(d)))
    return FACES[(k, 1 if d[k] >= 0 else -1)]


def side_up(roll_deg: float, pitch_deg: float) -> str:
    return face_along(up_vector(roll_deg, pitch_deg))


def face_struck(delta_v_body) -> str:
    """An impact pushes the box away from what it hit: the face struck is opposite the impulse."""
    return face_along(-np.asarray(delta_v_body, float))


def orientation(roll_deg: float, pitch_deg: float) -> Orientation:
    return Orientation(
        float(roll_deg), float(pitch_deg), float(tilt_deg(roll_deg, pitch_deg)), side_up(roll_deg, pitch_deg)
    )


def orientation_from_acc(acc_mps2) -> Orientation:
    """Attitude of a box at rest from the mean specific force (what points up)."""
    a = np.asarray(acc_mps2, float)
    n = float(np.linalg.norm(a))
    if not n > 0:
        raise ValueError("no specific force to take the attitude from")
    return orientation(*roll_pitch_deg(a / n))
