"""GPS track in local metres: east/north/up about the first fix, speed, course, distance.

Positions exist at the samples where fixes arrived (`Samples` puts NaN between them). Between
two fixes no more than `max_gap_s` apart (the receiver's own cadence) the track is a cubic
Hermite curve through both fixes with the fixes' own velocity (speed and course) as tangents,
or a straight line when a fix has no velocity; those samples are `gps_valid`. A longer gap is an
outage: bridged by a straight line between the fixes either side and marked `gps_valid = 0`.
This is interpolation, not dead reckoning: a MEMS accelerometer of this grade integrated twice
leaves the road within seconds, and a gyro-and-speed dead reckoning would need the speed the
outage took away. Before the first and after the last fix the track is NaN.

Distance integrates the receiver's speed over ground (Doppler: no position noise in it) and
adds the path's steps where there is none (across outages, the bridge's chord), counting only
where the speed is at least `min_speed_mps`: a receiver standing still wanders by metres and
would otherwise log kilometres overnight. Course is NaN below that speed (it is undefined at rest).

`track` is the batch entry point; `CausalTrack` gives the same track sample by sample for live
data: between fixes the position runs on with the last fix's velocity (the Hermite curve needs
the next fix), and distance grows fix by fix by the same rule (`travelled_m`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pymap3d

MAX_GAP_S = 3.0  # the receiver's normal cadence: fixes further apart bound an outage
MIN_SPEED_MPS = 0.5  # below this the course is undefined and distance does not grow
WGS84_A_M = 6_378_137.0
WGS84_E2 = 6.694379990141317e-3


@dataclass
class Track:
    east_m: np.ndarray
    north_m: np.ndarray
    up_m: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_m: np.ndarray
    speed_mps: np.ndarray  # speed over ground
    course_deg: np.ndarray  # clockwise from true north, 0..360; NaN when slower than min_speed_mps
    distance_m: np.ndarray  # cumulative horizontal distance
    gps_valid: np.ndarray  # bool: at a fix or between fixes of the normal cadence
    origin: tuple[float, float, float] | None  # first fix (lat, lon, alt)
    outages: list[tuple[float, float]] = field(default_factory=list)  # (t_start, t_end) of bridged gaps
    n_fixes: int = 0


def velocity_en_mps(speed_mps, course_deg) -> tuple[np.ndarray, np.ndarray]:
    """East and north velocity of a fix from its speed and course; 0 where either is missing."""
    speed = np.asarray(speed_mps, dtype=np.float64)
    course = np.asarray(course_deg, dtype=np.float64)
    ok = np.isfinite(speed) & np.isfinite(course)
    return np.where(ok, speed * np.sin(np.radians(course)), 0.0), np.where(ok, speed * np.cos(np.radians(course)), 0.0)


def travelled_m(step_m, sog0_mps, sog1_mps, dt_s, speed0_mps, speed1_mps, min_speed_mps=MIN_SPEED_MPS) -> np.ndarray:
    """Distance over an interval: the receiver's speed over ground integrated (trapezoid) where both
    ends report one, else the path's step; nothing unless one end moves at min_speed_mps or more."""
    by_speed = 0.5 * (np.asarray(sog1_mps, dtype=np.float64) + sog0_mps) * dt_s
    step = np.where(np.isfinite(by_speed), by_speed, step_m)
    moving = (np.asarray(speed1_mps) >= min_speed_mps) | (np.asarray(speed0_mps) >= min_speed_mps)
    return np.where(np.isfinite(step) & moving, step, 0.0)


def _hermite(s, p0, p1, m0, m1):
    s2, s3 = s * s, s * s * s
    return (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1


def track(
    t_s: np.ndarray,
    lat_deg: np.ndarray,
    lon_deg: np.ndarray,
    alt_m: np.ndarray | None = None,
    speed_mps: np.ndarray | None = None,
    course_deg: np.ndarray | None = None,
    *,
    max_gap_s: float = MAX_GAP_S,
    min_speed_mps: float = MIN_SPEED_MPS,
    origin: tuple[float, float, float] | None = None,
) -> Track:
    """Local track of per-sample GPS fields (NaN between fixes); east, north and up from `origin`
    (lat, lon, alt), by default the first fix (fusion.windowed gives a file's first fix to each window)."""
    t = np.asarray(t_s, dtype=np.float64)
    n = t.shape[0]
    lat = np.asarray(lat_deg, dtype=np.float64)
    lon = np.asarray(lon_deg, dtype=np.float64)
    alt = np.full(n, np.nan) if alt_m is None else np.asarray(alt_m, dtype=np.float64)
    sog = np.full(n, np.nan) if speed_mps is None else np.asarray(speed_mps, dtype=np.float64)
    cog = np.full(n, np.nan) if course_deg is None else np.asarray(course_deg, dtype=np.float64)
    nan = np.full(n, np.nan)
    fix = np.flatnonzero(np.isfinite(lat) & np.isfinite(lon))
    if fix.size == 0:
        return Track(
            nan,
            nan.copy(),
            nan.copy(),
            nan.copy(),
            nan.copy(),
            nan.copy(),
            nan.copy(),
            nan.copy(),
            np.zeros(n),
            np.zeros(n, bool),
            None,
        )
    alt_fix = alt[fix]
    if np.isfinite(alt_fix).any():  # a 2D fix without altitude takes its neighbours'
        ok = np.isfinite(alt_fix)
        alt_fix = np.interp(t[fix], t[fix][ok], alt_fix[ok])
    else:
        alt_fix = np.zeros(fix.size)
    if origin is None:
        origin = (float(lat[fix[0]]), float(lon[fix[0]]), float(alt_fix[0]))
    e_f, n_f, u_f = pymap3d.geodetic2enu(lat[fix], lon[fix], alt_fix, *origin)
    e_f, n_f, u_f = (np.asarray(x, dtype=np.float64).reshape(-1) for x in (e_f, n_f, u_f))
    v_ok = np.isfinite(sog[fix]) & np.isfinite(cog[fix])
    ve, vn = velocity_en_mps(sog[fix], cog[fix])

    east, north, up = nan.copy(), nan.copy(), nan.copy()
    valid = np.zeros(n, dtype=bool)
    east[fix], north[fix], up[fix] = e_f, n_f, u_f
    valid[fix] = True
    outages: list[tuple[float, float]] = []
    inside = np.flatnonzero((t > t[fix[0]]) & (t < t[fix[-1]]))
    inside = inside[~np.isin(inside, fix)]
    k = np.searchsorted(t[fix], t[inside], side="right") - 1  # the fix before each sample
    t0, t1 = t[fix][k], t[fix][k + 1]
    gap = t1 - t0
    s = (t[inside] - t0) / gap
    normal = gap <= max_gap_s
    herm = normal & v_ok[k] & v_ok[k + 1]
    lin_e = e_f[k] + s * (e_f[k + 1] - e_f[k])
    lin_n = n_f[k] + s * (n_f[k + 1] - n_f[k])
    east[inside] = np.where(herm, _hermite(s, e_f[k], e_f[k + 1], ve[k] * gap, ve[k + 1] * gap), lin_e)
    north[inside] = np.where(herm, _hermite(s, n_f[k], n_f[k + 1], vn[k] * gap, vn[k + 1] * gap), lin_n)
    up[inside] = u_f[k] + s * (u_f[k + 1] - u_f[k])
    valid[inside] = normal
    for j in np.flatnonzero(np.diff(t[fix]) > max_gap_s):
        outages.append((float(t[fix[j]]), float(t[fix[j + 1]])))

    lat_o, lon_o, alt_o = pymap3d.enu2geodetic(east, north, up, *origin)
    lat_o, lon_o, alt_o = (np.asarray(x, dtype=np.float64).reshape(-1) for x in (lat_o, lon_o, alt_o))
    lat_o[fix], lon_o[fix], alt_o[fix] = lat[fix], lon[fix], alt_fix

    # speed: the fix's own where reported, else from the fixes' displacement; outages: the bridge's mean speed
    step_fix = np.hypot(np.diff(e_f), np.diff(n_f)) / np.maximum(np.diff(t[fix]), 1e-9)
    derived = np.concatenate([[step_fix[0] if step_fix.size else 0.0], step_fix])
    speed_fix = np.where(np.isfinite(sog[fix]), sog[fix], derived)
    speed = nan.copy()
    speed[fix] = speed_fix
    speed[inside] = np.where(
        normal, speed_fix[k] + s * (speed_fix[k + 1] - speed_fix[k]), step_fix[k] if step_fix.size else 0.0
    )

    # course: circular interpolation of the fixes' course (or the bridge's bearing)
    bearing = np.degrees(np.arctan2(np.diff(e_f), np.diff(n_f))) % 360.0
    c_der = np.concatenate([[bearing[0] if bearing.size else np.nan], bearing])
    course_fix = np.where(np.isfinite(cog[fix]), cog[fix], c_der)
    ce, cn = np.sin(np.radians(course_fix)), np.cos(np.radians(course_fix))
    course = nan.copy()
    course[fix] = course_fix % 360.0
    ie = ce[k] + s * (ce[k + 1] - ce[k])
    inn = cn[k] + s * (cn[k + 1] - cn[k])
    course[inside] = np.where(normal, np.degrees(np.arctan2(ie, inn)) % 360.0, bearing[k] if bearing.size else np.nan)
    course = np.where(speed >= min_speed_mps, course, np.nan)

    # distance: the receiver's (Doppler) speed integrated where it reports one, the path's
    # steps elsewhere (and across outages). Position noise of a few metres per fix would add
    # ~5 % to every kilometre at road speeds if the steps were summed; Doppler speed has none.
    step = np.hypot(np.diff(east), np.diff(north))
    sog_s = np.full(n, np.nan)
    reported = np.isfinite(sog[fix])
    if reported.any():
        sog_s[inside] = np.where(normal & reported[k] & reported[k + 1], speed[inside], np.nan)
        sog_s[fix[reported]] = sog[fix[reported]]
    step = travelled_m(step, sog_s[:-1], sog_s[1:], np.diff(t), speed[:-1], speed[1:], min_speed_mps)
    distance = np.concatenate([[0.0], np.cumsum(step)])
    return Track(east, north, up, lat_o, lon_o, alt_o, speed, course, distance, valid, origin, outages, int(fix.size))


class CausalTrack:
    """`track` sample by sample: ENU about the first fix; up to `max_gap_s` after a fix the position
    runs on with that fix's velocity (`gps_valid` 1), beyond it is held where that left it and marked
    `gps_valid` 0. Distance grows at each fix by `travelled_m` over the interval from the last one."""

    def __init__(self, max_gap_s: float = MAX_GAP_S, min_speed_mps: float = MIN_SPEED_MPS):
        self.max_gap_s = max_gap_s
        self.min_speed_mps = min_speed_mps
        self.origin: tuple[float, float, float] | None = None
        self.distance_m = 0.0
        self._fix: dict | None = None  # the last fix: t, ENU, velocity, speed, course, lat, lon

    def on_fix(
        self, t_s: float, lat_deg: float, lon_deg: float, alt_m: float, speed_mps: float, course_deg: float
    ) -> None:
        alt = alt_m if math.isfinite(alt_m) else 0.0
        if self.origin is None:
            self.origin = (lat_deg, lon_deg, alt)
        e, n, u = (float(v) for v in pymap3d.geodetic2enu(lat_deg, lon_deg, alt, *self.origin))
        ve, vn = (float(v) for v in velocity_en_mps(speed_mps, course_deg))
        last = self._fix
        if last is not None:
            self.distance_m += float(
                travelled_m(
                    math.hypot(e - last["east"], n - last["north"]),
                    last["speed"],
                    speed_mps,
                    t_s - last["t"],
                    last["speed"],
                    speed_mps,
                    self.min_speed_mps,
                )
            )
        moving = speed_mps >= self.min_speed_mps
        self._fix = {
            "t": t_s,
            "east": e,
            "north": n,
            "up": u,
            "ve": ve,
            "vn": vn,
            "speed": speed_mps,
            "course": course_deg if moving else math.nan,
            "lat": lat_deg,
            "lon": lon_deg,
        }

    @property
    def last_speed_mps(self) -> float:
        return self._fix["speed"] if self._fix is not None else math.nan

    def at(self, t_s: float, at_fix: bool) -> dict:
        """The track columns at t_s (empty before the first fix); at_fix: a fix arrived at this sample."""
        f = self._fix
        if f is None:
            return {}
        dt = t_s - f["t"]
        if at_fix or dt <= self.max_gap_s:
            valid, speed, course = 1.0, f["speed"], f["course"]
        else:  # an outage: held where the last fix's velocity took it
            dt, valid, speed, course = self.max_gap_s, 0.0, math.nan, math.nan
        e, n = f["east"] + f["ve"] * dt, f["north"] + f["vn"] * dt
        lat, lon = f["lat"], f["lon"]
        if not at_fix:
            lat, lon = _step_geodetic(lat, lon, e - f["east"], n - f["north"])
        return {
            "east_m": e,
            "north_m": n,
            "up_m": f["up"],
            "lat_deg": lat,
            "lon_deg": lon,
            "speed_mps": speed,
            "course_deg": course,
            "distance_m": self.distance_m,
            "gps_valid": valid,
        }


def _step_geodetic(lat_deg: float, lon_deg: float, de_m: float, dn_m: float) -> tuple[float, float]:
    """Latitude and longitude a few hundred metres east/north of a point, by the WGS84 radii of
    curvature there (exact to millimetres at that range; pymap3d.enu2geodetic iterates, at 0.5 ms
    a call, too slow for every live sample)."""
    s = math.sin(math.radians(lat_deg))
    w = math.sqrt(1.0 - WGS84_E2 * s * s)
    meridian = WGS84_A_M * (1.0 - WGS84_E2) / (w * w * w)
    normal = WGS84_A_M / w
    return (
        lat_deg + math.degrees(dn_m / meridian),
        lon_deg + math.degrees(de_m / (normal * max(math.cos(math.radians(lat_deg)), 1e-6))),
    )
