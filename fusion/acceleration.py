"""The accelerometer is not gravity in a turn or a brake: what the filter does about it.

Two mechanisms, both physics rather than per-dataset tuning:

1. With a GPS fix the vehicle's own acceleration is removed. The paper's body frame is the
   vehicle frame (X forward), so the velocity in body axes is v_b = V x_hat and
       a_b = dv_b/dt + w x v_b = [dV/dt, V wz, -V wy]
   (longitudinal plus centripetal). The filter subtracts a_b from the specific force.
2. Whatever is left (no fix, vibration, hand motion, shocks) is treated as coloured noise.
   Its size is tracked as an envelope m^2 of the evidence: the norm deviation (|a|/g - 1)^2 and
   the part of the innovation the tilt covariance does not explain. A disturbance with
   variance m^2 and correlation time tau_c has the low-frequency power of white noise of
   variance m^2 * 2 tau_c / dt, so that is what the EKF is told:
       R = sigma_acc^2 + m^2 * 2 tau_c / dt.
   The filter then averages the accelerometer over many correlation times - rotated through
   the gyro transition, i.e. in an almost-inertial frame, where bounded velocity makes the
   motion average out - and rides on the gyros through turns, brakes and shocks.
"""

from __future__ import annotations

import math

import numpy as np

from fusion.jit import jit

G0_MPS2 = 9.80665
GPS_MAX_GAP_S = 3.0  # fixes further apart than this are not interpolated or differenced


@jit(inline=True)
def motion_envelope(m2_prev, y0, y1, y2, nu0, nu1, nu2, p_tilt, noise2, decay, innov_weight):
    """New envelope of the non-gravity acceleration power (g^2): fast attack, exponential decay.

    Evidence beyond what sensor noise (noise2 per axis) and the tilt covariance explain;
    decay = exp(-dt / motion_decay_s).
    """
    ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    d = ny - 1.0
    e = max(0.0, d * d - noise2)
    excess = nu0 * nu0 + nu1 * nu1 + nu2 * nu2 - 3.0 * (p_tilt + noise2)
    if excess > 0.0:
        e = max(e, innov_weight * excess)
    decayed = m2_prev * decay  # decay = exp(-dt / memory time)
    return max(e, decayed)


@jit(inline=True)
def acc_noise_variance(sigma_acc, m2, corr_s, dt):
    """R of the accelerometer measurement (g^2): white sensor noise plus coloured motion."""
    return sigma_acc * sigma_acc + m2 * 2.0 * corr_s / max(dt, 1e-6)


@jit(inline=True)
def lever_residual_g(lever_m, w, corr_s):
    """The residual motion (g) an average over corr_s leaves when the sensor turns at w (rad/s)
    about a point lever_m away: its velocity changes by about lever_m * |w| within the window, so
    the averaged acceleration keeps about lever_m * |w| / corr_s. A hand turning slowly accelerates
    little, so the average is nearly gravity; turning fast, less so. 0 when lever_m is 0."""
    if not (lever_m > 0.0 and corr_s > 0.0):
        return 0.0
    rate = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    return lever_m * rate / (corr_s * G0_MPS2)


def gps_speed_profile(t_s: np.ndarray, speed_mps: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Centred (after-the-fact) speed V and dV/dt at every sample from the fixes; NaN where no fix is near.

    Used by the batch path; the streaming filter extrapolates causally from the last two fixes
    instead (fusion.attitude), so the two agree only when smooth=False is not using this.
    """
    n = t_s.shape[0]
    v = np.full(n, np.nan)
    dv = np.full(n, np.nan)
    if speed_mps is None:
        return v, dv
    speed = np.asarray(speed_mps, float)
    idx = np.flatnonzero(np.isfinite(speed))
    if idx.size == 0:
        return v, dv
    tf, vf = t_s[idx], speed[idx]
    if idx.size == 1:
        near = np.abs(t_s - tf[0]) <= GPS_MAX_GAP_S / 2
        v[near] = vf[0]
        dv[near] = 0.0
        return v, dv
    dvf = np.gradient(vf, tf)
    gaps = np.diff(tf)
    j = np.clip(np.searchsorted(tf, t_s, side="right") - 1, 0, idx.size - 2)
    inside = (t_s >= tf[0]) & (t_s <= tf[-1]) & (gaps[j] <= GPS_MAX_GAP_S)
    edge = ((t_s < tf[0]) & (tf[0] - t_s <= GPS_MAX_GAP_S / 2)) | ((t_s > tf[-1]) & (t_s - tf[-1] <= GPS_MAX_GAP_S / 2))
    v_i = np.interp(t_s, tf, vf)
    dv_i = np.interp(t_s, tf, dvf)
    ok = inside | edge
    v[ok] = v_i[ok]
    dv[ok] = dv_i[ok]
    return v, dv


def vehicle_acceleration(gyro_rps: np.ndarray, speed_mps: np.ndarray, dspeed_mps2: np.ndarray) -> np.ndarray:
    """a_b = [dV/dt, V wz, -V wy] in m/s^2 (zero where the speed is unknown)."""
    v = np.nan_to_num(speed_mps)
    dv = np.nan_to_num(dspeed_mps2)
    return np.stack([dv, v * gyro_rps[:, 2], -v * gyro_rps[:, 1]], axis=1)


FLYING_AIRSPEED_MPS = 10.0  # above this the pitot's airspeed is the speed along body X
MOVING_SPEED_MPS = 0.5  # GPS speed over ground below this adds no climb (standing, it would be noise)
SPEED_WINDOW_S = 1.0  # climb rate and airspeed are taken over the second before each fix


def _trailing_mean(t_s: np.ndarray, x: np.ndarray, window_s: float) -> np.ndarray:
    """Mean of x over (t - window_s, t] at every sample (causal, NaN-aware)."""
    ok = np.isfinite(x)
    c = np.concatenate([[0.0], np.cumsum(np.where(ok, x, 0.0))])
    k = np.concatenate([[0], np.cumsum(ok)])
    lo = np.searchsorted(t_s, t_s - window_s, side="right")
    hi = np.arange(1, t_s.shape[0] + 1)
    cnt = k[hi] - k[lo]
    return np.where(cnt > 0, (c[hi] - c[lo]) / np.maximum(cnt, 1), np.nan)


def speed_along_x(
    t_s: np.ndarray,
    gps_speed_mps: np.ndarray | None,
    baro_alt_m: np.ndarray | None = None,
    airspeed_mps: np.ndarray | None = None,
) -> np.ndarray | None:
    """The vehicle's speed along body X at each GPS fix (NaN between fixes), from the second before it.

    The vehicle moves along its X axis, so its speed there is the 3D speed, not the horizontal
    speed over ground: the GPS speed with the barometric climb rate as the vertical part. An
    aircraft moves along X through the air: flying, its speed along X is the pitot's airspeed
    (in wind the ground speed differs by the wind, and the turn's acceleration is w x v_air).
    Causal, so the batch and the live path see the same numbers.
    """
    if gps_speed_mps is None:
        return None
    v = np.asarray(gps_speed_mps, dtype=np.float64).copy()
    fix = np.isfinite(v)
    if baro_alt_m is not None and np.isfinite(baro_alt_m).any():
        # climb: the mean height of the last second minus that of the second before; only where the
        # vehicle moves over the ground (standing, the pressure's noise is all this would add)
        z = _trailing_mean(t_s, np.asarray(baro_alt_m, dtype=np.float64), SPEED_WINDOW_S)
        j = np.searchsorted(t_s, t_s - SPEED_WINDOW_S, side="left")
        span = t_s - t_s[j]
        climb = np.where(span > 0.5 * SPEED_WINDOW_S, (z - z[j]) / np.where(span > 0, span, 1.0), 0.0)
        climb = np.nan_to_num(climb)
        moving = fix & (v >= MOVING_SPEED_MPS)
        v[moving] = np.hypot(v[moving], climb[moving])
    if airspeed_mps is not None and np.isfinite(airspeed_mps).any():
        va = _trailing_mean(t_s, np.asarray(airspeed_mps, dtype=np.float64), SPEED_WINDOW_S)
        flying = fix & flying_at(t_s, airspeed_mps)
        v[flying] = va[flying]
    return v


def flying_at(t_s: np.ndarray, airspeed_mps: np.ndarray | None) -> np.ndarray:
    """Where `speed_along_x` takes the pitot's airspeed (its mean over the second before, above
    FLYING_AIRSPEED_MPS) rather than the GPS's speed over the ground: bool per sample."""
    if airspeed_mps is None or not np.isfinite(airspeed_mps).any():
        return np.zeros(t_s.shape[0], dtype=bool)
    va = _trailing_mean(t_s, np.asarray(airspeed_mps, dtype=np.float64), SPEED_WINDOW_S)
    return np.isfinite(va) & (va > FLYING_AIRSPEED_MPS)


class CausalSpeedAlongX:
    """`speed_along_x` one sample at a time, for a live stream: at each fix the same number the batch
    computes there, by running the batch function over the samples it reads (the last two windows)."""

    def __init__(self) -> None:
        self.flying = False  # the last fix's speed is the airspeed (flying_at), not the GPS's
        self._t: list[float] = []
        self._alt: list[float] = []
        self._air: list[float] = []

    def update(
        self, t_s: float, gps_speed_mps: float, baro_alt_m: float = math.nan, airspeed_mps: float = math.nan
    ) -> float:
        """This sample's speed along X: NaN without a fix, as the batch between fixes."""
        self._t.append(float(t_s))
        self._alt.append(float(baro_alt_m))
        self._air.append(float(airspeed_mps))
        # the batch reads back to (t_j - window, t] with t_j >= t - window: nothing older than 2 windows
        keep = 0
        while self._t[keep] <= t_s - 2.0 * SPEED_WINDOW_S:
            keep += 1
        if keep:
            del self._t[:keep], self._alt[:keep], self._air[:keep]
        if not math.isfinite(gps_speed_mps):
            return math.nan
        n = len(self._t)
        v = np.full(n, np.nan)
        v[-1] = gps_speed_mps
        t = np.array(self._t)
        air = np.array(self._air)
        self.flying = bool(flying_at(t, air)[-1])
        return float(speed_along_x(t, v, np.array(self._alt), air)[-1])
