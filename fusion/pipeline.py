"""Samples (or a raw segment) in, every fused column of fusion.columns out.

The batch path: GPS vehicle acceleration removed with a centred speed profile, the attitude
filter forward and (smooth=True, the default for dumps) the RTS smoother back, true heading
through the World Magnetic Model declination at the first fix, then altitude, airspeed and
track from fusion.airdata and fusion.track. smooth=False gives the forward filter alone,
which is what fusion.stream computes sample by sample.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from fusion import airdata, geomag
from fusion.acceleration import flying_at, gps_speed_profile, speed_along_x, vehicle_acceleration
from fusion.attitude import F_COURSE_USED, STILL_SPEED_MPS, FilterParams
from fusion.calibration import Calibration
from fusion.columns import FUSED_COLUMNS
from fusion.conversion import samples_from_segment
from fusion.estimation import AttitudeEstimate, estimate, forward_estimate_learning
from fusion.euler import people_angles_deg, tilt_std_deg
from fusion.heading import course_rows
from fusion.motion_model import resolved
from fusion.samples import Samples
from fusion.stillness import gyro_noise_density_at_rest
from fusion.track import track
from ingest.records import Segment

Progress = Callable[[float, str], None]
MAG_REFERENCE_TOLERANCE = 0.15
HEADING_UNKNOWN_STD_DEG = 90.0  # a heading this uncertain is shown as missing  # WMM norm is used as the reference only if the data agree this well


class FusionInputError(ValueError):
    """The samples cannot be fused (shape, order, no finite values); the message says which."""


def _validate(samples: Samples) -> int:
    n = len(samples)
    t = np.asarray(samples.t_s, float)
    if t.ndim != 1:
        raise FusionInputError("t_s must be one-dimensional")
    for name in ("gyro_rps", "acc_mps2"):
        a = np.asarray(getattr(samples, name))
        if a.shape != (n, 3):
            raise FusionInputError(f"{name} must have shape ({n}, 3), got {a.shape}")
    if n and not np.all(np.isfinite(t)):
        raise FusionInputError("t_s has non-finite values")
    if n > 1 and not np.all(np.diff(t) > 0):
        k = int(np.argmax(~(np.diff(t) > 0)))
        raise FusionInputError(f"t_s must be strictly increasing (sample {k + 1}: {t[k + 1]} after {t[k]})")
    return n


def _first_fix(samples: Samples) -> int | None:
    if samples.lat_deg is None or samples.lon_deg is None:
        return None
    ok = np.flatnonzero(np.isfinite(samples.lat_deg) & np.isfinite(samples.lon_deg))
    return int(ok[0]) if ok.size else None


def magnetic_reference(samples: Samples, declination_deg: float | None = None) -> tuple[np.ndarray, dict]:
    """(norm uT, dip rad, declination rad) for the filter, and what was used (for reports)."""
    info = {"declination_deg": 0.0, "declination_source": "none", "field_reference": "learnt"}
    ref = np.array([np.nan, np.nan, 0.0])
    k = _first_fix(samples)
    field = None
    if k is not None:
        alt = float(samples.alt_m[k]) if samples.alt_m is not None else math.nan
        utc = int(samples.utc_ms[k]) if samples.utc_ms is not None and samples.utc_ms[k] > 0 else 0
        field = geomag.field_at_fix(float(samples.lat_deg[k]), float(samples.lon_deg[k]), alt, utc)
    if declination_deg is not None:
        info.update(declination_deg=float(declination_deg), declination_source="given")
    elif field is not None:
        info.update(declination_deg=field.declination_deg, declination_source=field.model)
    ref[2] = math.radians(info["declination_deg"])
    if field is not None and samples.mag_ut is not None:
        norms = np.linalg.norm(samples.mag_ut, axis=1)
        med = float(np.nanmedian(norms)) if np.isfinite(norms).any() else float("nan")
        if abs(med - field.total_ut) <= MAG_REFERENCE_TOLERANCE * field.total_ut:
            ref[0] = field.total_ut
            ref[1] = math.radians(field.inclination_deg)
            info["field_reference"] = field.model
    return ref, info


def attitude_columns(est: AttitudeEstimate, has_mag: bool, hide_unknown_heading: bool = True) -> dict[str, np.ndarray]:
    """The people's angles and their spreads; hide_unknown_heading=False keeps a heading whose
    spread is still over HEADING_UNKNOWN_STD_DEG (the live page has always shown it). Without a
    magnetometer there is a heading only from the first GPS course on (F_COURSE_USED)."""
    roll, pitch, heading = people_angles_deg(est.r, est.psi_rad)
    roll_std, pitch_std = tilt_std_deg(est.r, est.p_rr)
    heading_std = np.rad2deg(np.sqrt(np.maximum(est.heading_var_rad2, 0.0)))
    if not has_mag:
        set_by_course = np.logical_or.accumulate((est.flags & F_COURSE_USED) != 0)
        heading = np.where(set_by_course, heading, np.nan)
        heading_std = np.where(set_by_course, heading_std, np.nan)
    if hide_unknown_heading:
        unknown = ~(heading_std <= HEADING_UNKNOWN_STD_DEG)  # the field never trusted yet: no heading
        heading = np.where(unknown, np.nan, heading)
    return {
        "roll_deg": roll,
        "pitch_deg": pitch,
        "heading_deg": heading,
        "roll_std_deg": roll_std,
        "pitch_std_deg": pitch_std,
        "heading_std_deg": heading_std,
    }


STILL_CONFIRM_S = 1.0  # batch: the GPS has said "standing" this long (live: its last two fixes)


def standing_for(t_s: np.ndarray, standing: np.ndarray, min_s: float) -> np.ndarray:
    """True where `standing` has held without a break for at least min_s up to this sample."""
    start = np.where(standing & ~np.concatenate([[False], standing[:-1]]), t_s, -np.inf)
    since = np.maximum.accumulate(start)
    return standing & (t_s - since >= min_s)


def _airspeed(
    samples: Samples, t_s: np.ndarray, gyro: np.ndarray, acc: np.ndarray, dp_zero: airdata.DpZero | None = None
) -> np.ndarray | None:
    """The pitot's true airspeed (fusion.airdata), or None without static and differential pressure."""
    if samples.pressure_pa is None or not np.isfinite(samples.pressure_pa).any():
        return None
    if samples.diff_pressure_pa is None or not np.isfinite(samples.diff_pressure_pa).any():
        return None
    return airdata.airspeed(
        samples.diff_pressure_pa,
        samples.pressure_pa,
        t_s=t_s,
        gyro_rps=gyro,
        acc_mps2=acc,
        temp_c=samples.temp_c,
        gps_speed_mps=samples.gps_speed_mps,
        dp_zero=dp_zero,
    ).airspeed_mps


def motion_speed(samples: Samples, t_s: np.ndarray, airspeed_mps: np.ndarray | None) -> np.ndarray | None:
    """Speed along body X at the fixes for the acceleration model: GPS with the barometric climb,
    the pitot's airspeed when flying (fusion.acceleration.speed_along_x)."""
    if samples.gps_speed_mps is None:
        return None
    baro = airdata.pressure_altitude_m(samples.pressure_pa) if samples.pressure_pa is not None else None
    return speed_along_x(t_s, samples.gps_speed_mps, baro, airspeed_mps)


def batch_params(samples: Samples, params: FilterParams | None) -> FilterParams:
    """params (default FilterParams()) with what they leave to the data decided from the samples:
    pass 2's motion model where it says auto (fusion.motion_model, GPS speed included), and the
    gyro's noise density at least what it shows standing still (gyro_noise_from_rest)."""
    p = resolved(params or FilterParams(), samples.t_s, samples.gyro_rps, samples.acc_mps2, samples.gps_speed_mps)
    if p.gyro_noise_from_rest:
        density = gyro_noise_density_at_rest(samples.t_s, samples.gyro_rps, samples.acc_mps2)
        if density > p.gyro_noise_density:  # False for NaN: nothing standing still to measure on
            p = replace(p, gyro_noise_density=density)
        p = replace(p, gyro_noise_from_rest=False)  # decided: a window or a second call keeps it
    return p


def fuse(
    samples: Samples,
    *,
    smooth: bool = True,
    params: FilterParams | None = None,
    declination_deg: float | None = None,
    qnh_pa: float | None = None,
    progress: Progress | None = None,
    mag_reference: np.ndarray | None = None,
    attitude: Callable[..., AttitudeEstimate] | None = None,
    track_origin: tuple[float, float, float] | None = None,
    dp_zero: airdata.DpZero | None = None,
) -> dict[str, np.ndarray]:
    """Every column of FUSED_COLUMNS at the sample rate (NaN where the inputs do not allow it).

    mag_reference: the filter's (norm uT, dip rad, declination rad) as `magnetic_reference` gives
    it, decided elsewhere; attitude: what estimates the attitude, with `estimate`'s arguments
    (fusion.windowed gives both: a file's first window's reference and its fixed-lag smoother);
    track_origin: the (lat, lon, alt) east, north and up are from (default: the first fix);
    dp_zero: the pitot's zero curve and still-time noise learned over the whole file
    (`airdata.learn_dp_zero`; default: learned from these samples)."""
    report = progress or (lambda fraction, stage: None)
    n = _validate(samples)
    nan = np.full(n, np.nan)
    out: dict[str, np.ndarray] = {name: nan.copy() for name in FUSED_COLUMNS}
    out["t_s"] = np.asarray(samples.t_s, float).copy()
    if samples.utc_ms is not None:
        out["utc_ms"] = np.asarray(samples.utc_ms, dtype=np.float64).copy()
    if n == 0:
        return out
    gyro = np.asarray(samples.gyro_rps, float)
    acc = np.asarray(samples.acc_mps2, float)
    has_mag = samples.mag_ut is not None and bool(np.isfinite(samples.mag_ut).all(axis=1).any())
    report(0.05, "attitude")
    if mag_reference is not None and has_mag:
        mref = np.asarray(mag_reference, dtype=np.float64)
    else:
        mref, _ = magnetic_reference(samples, declination_deg) if has_mag else (np.array([np.nan, np.nan, 0.0]), {})
    air = _airspeed(samples, out["t_s"], gyro, acc, dp_zero)
    gps_speed = motion_speed(samples, out["t_s"], air)
    if smooth:
        params = batch_params(samples, params)
        v, dv = gps_speed_profile(out["t_s"], gps_speed)
        # where the GPS has said "standing" for a second the fixes' speed differences are noise, not
        # acceleration (earlier, the profile's last metres of a hard stop are still braking)
        standing = standing_for(out["t_s"], v < STILL_SPEED_MPS, STILL_CONFIRM_S)
        acc_in = acc - vehicle_acceleration(gyro, np.where(standing, 0.0, v), np.where(standing, 0.0, dv))
        # the acceleration is already removed; the filter is told only where the vehicle stands
        # (speed 0 there: its own compensation then adds nothing)
        gps_in = np.where(standing, 0.0, np.nan)
    else:
        acc_in, gps_in = acc, gps_speed
    ground = ~flying_at(out["t_s"], air)
    mag_in = samples.mag_ut if has_mag else None
    course = course_rows(samples.gps_course_deg, samples.gps_speed_mps, samples.lat_deg, samples.lon_deg, n)
    if smooth or attitude is not None:
        est = (attitude or estimate)(out["t_s"], gyro, acc_in, mag_in, gps_in, mref, params, smooth, ground, course)
    else:  # the live filter's numbers: the gyro's noise learnt as it goes where params leave it to the data
        est, _ = forward_estimate_learning(out["t_s"], gyro, acc_in, mag_in, gps_in, mref, params, ground, course)
    out.update(attitude_columns(est, has_mag))
    report(0.6, "sensors")
    out["gyro_x_dps"], out["gyro_y_dps"], out["gyro_z_dps"] = np.rad2deg(gyro).T.copy()
    out["acc_x_mps2"], out["acc_y_mps2"], out["acc_z_mps2"] = acc.T.copy()
    if samples.mag_ut is not None:
        out["mag_x_ut"], out["mag_y_ut"], out["mag_z_ut"] = np.asarray(samples.mag_ut, float).T.copy()
    for name in ("pressure_pa", "diff_pressure_pa", "temp_c"):
        value = getattr(samples, name)
        if value is not None:
            out[name] = np.asarray(value, float).copy()
    report(0.7, "air data")
    if samples.pressure_pa is not None and np.isfinite(samples.pressure_pa).any():
        out["alt_m"] = airdata.altitude(
            samples.pressure_pa, t_s=out["t_s"], gps_alt_m=samples.alt_m, qnh_pa=qnh_pa
        ).alt_m
        if air is not None:
            out["airspeed_mps"] = air
    report(0.85, "track")
    if _first_fix(samples) is not None:
        tr = track(
            out["t_s"],
            samples.lat_deg,
            samples.lon_deg,
            samples.alt_m,
            samples.gps_speed_mps,
            samples.gps_course_deg,
            origin=track_origin,
        )
        for name in ("east_m", "north_m", "up_m", "lat_deg", "lon_deg", "speed_mps", "course_deg", "distance_m"):
            out[name] = getattr(tr, name)
        out["gps_valid"] = tr.gps_valid.astype(np.float64)
    elif samples.gps_speed_mps is not None and np.isfinite(samples.gps_speed_mps).any():
        out["speed_mps"] = np.asarray(samples.gps_speed_mps, float).copy()
    report(1.0, "done")
    return out


def fuse_segment(
    segment: Segment,
    calibration: Calibration | None = None,
    progress: Progress | None = None,
    *,
    smooth: bool = True,
) -> dict[str, np.ndarray]:
    """A raw segment (counts) through its board's calibration to the fused columns."""
    report = progress or (lambda fraction, stage: None)
    report(0.0, "calibration")
    samples = samples_from_segment(segment, calibration)

    def scaled(fraction: float, stage: str) -> None:
        report(0.02 + 0.98 * fraction, stage)

    params = FilterParams.for_board(segment.rate_hz)
    return fuse(samples, smooth=smooth, params=params, progress=scaled)
