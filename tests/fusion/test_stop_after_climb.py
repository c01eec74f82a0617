"""Issue 13: standing still after a climb, on a 10 % grade, for as long as the mountain road's
longest stop (200 s). The accelerometer then reads gravity and nothing else, so from a few seconds
after the car has stopped the tilt must stay within 0.2 deg of the accelerometer's (the direction
of its mean specific force over the stop), on the batch and the live path, at 5 and 100 Hz.

The motion is exact (tests/fusion/attitude_motion.py), the sensors the board's: the ADIS16100's
rate noise and quantisation, a gyro drift, the ADIS16209's noise and a few mg of bias, 1 Hz GPS
speeds with 0.05 m/s of noise. No simulator: the stop's length and grade are what the test says.
"""

import math

import numpy as np
import pytest
from attitude_motion import G, make_motion

from fusion.attitude import FilterParams
from fusion.pipeline import fuse

GRADE = 0.10  # 10 %: 5.7 deg
SPEED_MPS = 15.0
CLIMB_START_S, CLIMB_END_S = 30.0, 40.0  # the grade comes in over 10 s
BRAKE_S = 100.0  # braking at 1.5 m/s^2 on the grade, 10 s to standing
STOP_S = BRAKE_S + SPEED_MPS / 1.5
STOP_LENGTH_S = 200.0
SETTLE_S = 5.0  # "a few seconds" after the car has come to rest
TOLERANCE_DEG = 0.2
GYRO_DENSITY_DPS = 0.1  # ADIS16100, deg/s/sqrt(Hz)
GYRO_LSB_DPS = 0.2439
ACC_DENSITY_G = 0.17e-3  # ADIS16209, g/sqrt(Hz)


def _climb_and_stop(rate_hz: float, seed: int):
    """Level start, accelerate to 15 m/s, into a 10 % climb, brake to a standstill on it, stand 200 s."""
    t = np.arange(0.0, STOP_S + STOP_LENGTH_S, 1.0 / rate_hz)
    v = np.clip(1.5 * (t - 10.0), 0.0, SPEED_MPS)
    v = np.where(t > BRAKE_S, np.clip(SPEED_MPS - 1.5 * (t - BRAKE_S), 0.0, SPEED_MPS), v)
    dv = np.gradient(v, t)
    theta_end = math.atan(GRADE)
    ramp = np.clip((t - CLIMB_START_S) / (CLIMB_END_S - CLIMB_START_S), 0.0, 1.0)
    theta = theta_end * (3 * ramp**2 - 2 * ramp**3)  # smooth into the grade
    dtheta = np.gradient(theta, t)
    # along the road and normal to it (north-west-up, heading north): dv/dt and the vertical curve's v dtheta/dt
    along = np.stack([np.cos(theta), np.zeros_like(t), np.sin(theta)], axis=1)
    normal = np.stack([-np.sin(theta), np.zeros_like(t), np.cos(theta)], axis=1)
    accel = along * dv[:, None] + normal * (v * dtheta)[:, None]
    zeros = np.zeros_like(t)
    s, _ = make_motion(t, zeros, np.degrees(theta), zeros, accel_nwu=accel, gyro_bias_rps=np.radians([0.3, -0.2, 0.4]))
    rng = np.random.default_rng(seed)
    gyro_sigma = math.radians(math.hypot(GYRO_DENSITY_DPS * math.sqrt(rate_hz), GYRO_LSB_DPS / math.sqrt(12.0)))
    s.gyro_rps = s.gyro_rps + rng.normal(0.0, gyro_sigma, s.gyro_rps.shape)
    acc_sigma = ACC_DENSITY_G * G * math.sqrt(rate_hz)
    s.acc_mps2 = s.acc_mps2 + np.array([0.02, -0.03, 0.01]) + rng.normal(0.0, acc_sigma, s.acc_mps2.shape)
    fix = np.mod(np.round(t * rate_hz), rate_hz) == 0
    speed = np.abs(v * np.cos(theta) + rng.normal(0.0, 0.05, t.shape))
    s.gps_speed_mps = np.where(fix, speed, np.nan)
    return s, t


def _up(roll_deg, pitch_deg):
    r, p = np.deg2rad(roll_deg), np.deg2rad(pitch_deg)
    return np.stack([np.sin(p), np.cos(p) * np.sin(r), np.cos(p) * np.cos(r)], axis=-1)


@pytest.mark.parametrize("smooth", [pytest.param(True, id="batch"), pytest.param(False, id="live")])
@pytest.mark.parametrize("rate_hz", [5.0, 100.0])
def test_tilt_holds_the_accelerometers_through_a_long_stop_on_a_10_percent_grade(rate_hz, smooth):
    worst = []
    for seed in (1, 2):
        s, t = _climb_and_stop(rate_hz, seed)
        out = fuse(s, smooth=smooth, params=FilterParams.for_board(rate_hz))
        up = _up(out["roll_deg"], out["pitch_deg"])
        standing = t >= STOP_S + 0.5
        g = s.acc_mps2[standing].mean(axis=0)
        g /= np.linalg.norm(g)
        assert math.degrees(math.acos(g[2])) > 5.0  # the grade, as the accelerometer sees it
        settled = t >= STOP_S + SETTLE_S
        off_deg = np.degrees(np.arccos(np.clip(up[settled] @ g, -1.0, 1.0)))
        assert np.isfinite(off_deg).all()
        worst.append(float(off_deg.max()))
    assert max(worst) <= TOLERANCE_DEG, f"tilt off the accelerometer's by up to {max(worst):.3f} deg standing still"
