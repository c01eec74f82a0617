"""Altitude from static pressure and airspeed from differential pressure.

Altitude: the ISA troposphere, h = T0/L (1 - (p/p_ref)^(R L/g0)), with p_ref the pressure at
mean sea level: a given QNH, or learned from GPS fixes (each fix's pressure and altitude give a
p_ref; their running median follows the weather over `gps_window_s`), or 1013.25 hPa (pressure
altitude). The MPXA4115's transfer function is applied upstream (`ingest.hardware`).

Airspeed: true airspeed from the compressible (isentropic, subsonic) pitot relation
    v = sqrt(2 gamma/(gamma-1) p/rho ((dp/p + 1)^((gamma-1)/gamma) - 1)),  rho = p / (R_d T),
exact for dry air below Mach 1; the incompressible sqrt(2 dp/rho) reads 0.2 % high at 30 m/s
and 0.9 % at 60 m/s, so the compressible form costs nothing and removes that bias. T is the
board's temperature (the box's air: up to a few kelvin from outside, ~0.2 % of v per K/3) or
the ISA temperature at the pressure altitude when none is given.

The SM5651's zero drifts; it is learned from every period the box stands still (gyro and
accelerometer quiet, and GPS speed under 0.5 m/s where there is a fix: a steady cruise is quiet
too), interpolated between them. A corrected dp within 3 sigma of the still-time noise reads 0
(`floor_mps`); negative dp (flow from behind, noise) reads 0; missing dp stays NaN.
A parked pitot facing the wind sees dynamic pressure too: still periods gustier than the
calmest one are not taken as the zero. A wind as steady as still air at every stop cannot be
told from the zero and is learned as one (the airspeed then reads low).

Two entry points per quantity, one implementation of each formula: `altitude` and `airspeed`
for a whole recording (batch), `CausalAltitude` and `CausalAirspeed` sample by sample for live
data, which cannot see the future: the sea-level reference is the median of the last fixes
instead of a centred one, and the dp zero is learned from the samples the attitude filter
flags at rest so far instead of from every still period of the recording.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from fusion.stillness import still_mask, still_periods

T0_K = 288.15
P0_PA = 101_325.0
LAPSE_K_PER_M = 0.0065
R_DRY = 287.05287  # J/(kg K)
G0 = 9.80665
GAMMA = 1.4
_EXP = G0 / (R_DRY * LAPSE_K_PER_M)  # 5.25588
KELVIN = 273.15
STILL_GPS_SPEED_MPS = 0.5
GPS_NEAR_S = 2.0  # a fix this close says whether the box moves
MIN_STILL_S = 5.0
DP_SIGMA_FLOOR = 3.0  # a corrected dp within this many still-time sigmas reads 0


def pressure_altitude_m(pressure_pa, p_ref_pa=P0_PA) -> np.ndarray:
    """ISA altitude above the level where the pressure is `p_ref_pa`."""
    p = np.asarray(pressure_pa, dtype=np.float64)
    return T0_K / LAPSE_K_PER_M * (1.0 - (p / np.asarray(p_ref_pa, dtype=np.float64)) ** (1.0 / _EXP))


def sea_level_pressure_pa(pressure_pa, alt_m) -> np.ndarray:
    """The p_ref (QNH-like) that makes `pressure_altitude_m(pressure_pa, p_ref)` equal `alt_m`."""
    return (
        np.asarray(pressure_pa, dtype=np.float64)
        / (1.0 - LAPSE_K_PER_M * np.asarray(alt_m, dtype=np.float64) / T0_K) ** _EXP
    )


def isa_temperature_c(alt_m) -> np.ndarray:
    return T0_K - LAPSE_K_PER_M * np.asarray(alt_m, dtype=np.float64) - KELVIN


def air_density_kgpm3(pressure_pa, temp_c) -> np.ndarray:
    return np.asarray(pressure_pa, dtype=np.float64) / (R_DRY * (np.asarray(temp_c, dtype=np.float64) + KELVIN))


def air_temperature_c(temp_c, pressure_pa) -> np.ndarray:
    """The board's temperature where it has one, else the ISA temperature at the pressure altitude."""
    isa = isa_temperature_c(pressure_altitude_m(pressure_pa))
    if temp_c is None:
        return isa
    temp = np.asarray(temp_c, dtype=np.float64)
    return np.where(np.isfinite(temp), temp, isa)


def true_airspeed_mps(dp_pa, pressure_pa, temp_c) -> np.ndarray:
    """Compressible pitot relation; dp <= 0 gives 0, NaN stays NaN."""
    dp = np.asarray(dp_pa, dtype=np.float64)
    p = np.asarray(pressure_pa, dtype=np.float64)
    T = np.asarray(temp_c, dtype=np.float64) + KELVIN
    k = (GAMMA - 1.0) / GAMMA
    with np.errstate(invalid="ignore", divide="ignore"):
        # ratio^k - 1 as expm1(k log1p(dp / p)): the difference of two numbers near 1 lost about
        # log10(p / dp) digits at low dp, and with them the agreement of any two pow implementations
        v2 = 2.0 / k * R_DRY * T * np.expm1(k * np.log1p(np.maximum(dp, 0.0) / p))
    return np.sqrt(np.maximum(v2, 0.0))


def floored_airspeed_mps(dp_corrected_pa, pressure_pa, temp_c, floor_pa) -> np.ndarray:
    """True airspeed of the zero-corrected dp, 0 within the still-time noise floor."""
    corrected = np.asarray(dp_corrected_pa, dtype=np.float64)
    return np.where(corrected <= floor_pa, 0.0, true_airspeed_mps(corrected, pressure_pa, temp_c))


@dataclass
class Altitude:
    alt_m: np.ndarray  # (N,) metres above mean sea level (pressure altitude when reference is "standard")
    p_ref_pa: np.ndarray  # (N,) the sea-level reference used at each sample
    reference: str  # "qnh" | "gps" | "standard"
    n_fixes: int  # GPS fixes that set the reference


def altitude(
    pressure_pa: np.ndarray,
    *,
    t_s: np.ndarray | None = None,
    gps_alt_m: np.ndarray | None = None,
    qnh_pa: float | None = None,
    gps_window_s: float = 600.0,
) -> Altitude:
    """Barometric altitude referenced to a QNH if given, else to the GPS fixes, else ISA."""
    p = np.atleast_1d(np.asarray(pressure_pa, dtype=np.float64))
    n = p.shape[0]
    if qnh_pa is not None:
        if not (80_000.0 <= qnh_pa <= 110_000.0):
            raise ValueError(f"QNH {qnh_pa} Pa is not a sea-level pressure (80..110 kPa)")
        ref = np.full(n, float(qnh_pa))
        return Altitude(pressure_altitude_m(p, ref), ref, "qnh", 0)
    if gps_alt_m is not None:
        g = np.asarray(gps_alt_m, dtype=np.float64)
        fix = np.flatnonzero(np.isfinite(g) & np.isfinite(p))
        if fix.size:
            t = np.arange(n, dtype=np.float64) if t_s is None else np.asarray(t_s, dtype=np.float64)
            ref_fix = sea_level_pressure_pa(p[fix], g[fix])
            ref = _running_median_interp(t, fix, ref_fix, gps_window_s)
            return Altitude(pressure_altitude_m(p, ref), ref, "gps", int(fix.size))
    ref = np.full(n, P0_PA)
    return Altitude(pressure_altitude_m(p, ref), ref, "standard", 0)


def _running_median_interp(t: np.ndarray, idx: np.ndarray, values: np.ndarray, window_s: float) -> np.ndarray:
    """Centred running median of values at t[idx] over window_s, interpolated to every t, held at the ends."""
    tf = t[idx]
    if tf[-1] - tf[0] <= window_s:
        return np.full(t.shape[0], float(np.median(values)))
    # evaluated on a grid of window/60 steps: the weather does not change faster than that
    grid = np.arange(tf[0], tf[-1] + window_s / 60.0, window_s / 60.0)
    lo = np.searchsorted(tf, grid - window_s / 2, side="left")
    hi = np.searchsorted(tf, grid + window_s / 2, side="right")
    keep = hi > lo
    smooth = np.array([np.median(values[a:b]) for a, b in zip(lo[keep], hi[keep])])
    return np.interp(t, grid[keep], smooth)


@dataclass
class Airspeed:
    airspeed_mps: np.ndarray  # (N,) true airspeed; 0 below the noise floor; NaN where dp is missing
    dp_corrected_pa: np.ndarray  # (N,) dp with the learned zero removed
    zero_offset_pa: np.ndarray  # (N,) the zero removed at each sample
    zero_source: str  # "still" (learned) | "given" | "none"
    noise_pa: float  # dp noise while still (robust sigma); NaN when not learned
    floor_mps: float  # airspeeds below this read 0
    still_periods: int


@dataclass(frozen=True)
class DpZero:
    """The differential-pressure zero a whole recording's still periods give: each calm period's
    centre and median dp (the zero is interpolated between them, held at the ends) and the
    still-time noise (robust sigma of dp about that zero). Learned once over a file, it can be
    given to `airspeed` for any part of it (fusion.windowed: the windows see 300 s, not the file)."""

    centres_s: np.ndarray  # (K,) the calm still periods' centre times
    medians_pa: np.ndarray  # (K,) their median dp
    noise_pa: float  # NaN when no period was learned
    still_periods: int  # K

    def at(self, t_s: np.ndarray) -> np.ndarray:
        """The zero at each time (0 where none was learned)."""
        t = np.asarray(t_s, dtype=np.float64)
        return np.interp(t, self.centres_s, self.medians_pa) if self.still_periods else np.zeros(t.shape[0])


def learn_dp_zero(
    diff_pressure_pa: np.ndarray,
    *,
    t_s: np.ndarray,
    gyro_rps: np.ndarray,
    acc_mps2: np.ndarray,
    gps_speed_mps: np.ndarray | None = None,
) -> DpZero:
    """The zero from every calm still period of the recording (see the module's docstring)."""
    dp = np.asarray(diff_pressure_pa, dtype=np.float64)
    t = np.asarray(t_s, dtype=np.float64)
    mask = still_mask(t, acc_mps2, gyro_rps) & np.isfinite(dp)
    if gps_speed_mps is not None:
        mask &= ~moving_by_gps(t, np.asarray(gps_speed_mps, dtype=np.float64))
    periods = _calm(still_periods(t, mask, min_duration_s=MIN_STILL_S), dp)
    if not periods:
        return DpZero(np.zeros(0), np.zeros(0), float("nan"), 0)
    centres = np.array([0.5 * (t[a.start] + t[a.stop - 1]) for a in periods])
    medians = np.array([np.median(dp[a.start : a.stop]) for a in periods])
    still_idx = np.concatenate([np.arange(a.start, a.stop) for a in periods])
    resid = dp[still_idx] - np.interp(t[still_idx], centres, medians)
    noise = float(1.4826 * np.median(np.abs(resid - np.median(resid))))
    return DpZero(centres, medians, noise, len(periods))


def airspeed(
    diff_pressure_pa: np.ndarray,
    pressure_pa: np.ndarray,
    *,
    t_s: np.ndarray,
    gyro_rps: np.ndarray | None = None,
    acc_mps2: np.ndarray | None = None,
    temp_c: np.ndarray | None = None,
    gps_speed_mps: np.ndarray | None = None,
    zero_offset_pa: float | None = None,
    sigma_floor: float = DP_SIGMA_FLOOR,
    dp_zero: DpZero | None = None,
) -> Airspeed:
    """Airspeed with the differential-pressure zero learned while the box stands still.

    `zero_offset_pa` skips learning (a bench zero, already in the calibration, needs nothing
    here: `samples_from_segment` subtracts it). `dp_zero`: the zero curve and noise already
    learned (`learn_dp_zero` over the whole file, when these samples are only part of it).
    Without gyro/acc the zero cannot be learned and the raw dp is used.
    """
    dp = np.asarray(diff_pressure_pa, dtype=np.float64)
    p = np.asarray(pressure_pa, dtype=np.float64)
    t = np.asarray(t_s, dtype=np.float64)
    n = dp.shape[0]
    temp = air_temperature_c(temp_c, p)
    noise = float("nan")
    n_still = 0
    if zero_offset_pa is not None:
        zero = np.full(n, float(zero_offset_pa))
        source = "given"
    elif dp_zero is not None or (gyro_rps is not None and acc_mps2 is not None and n > 2):
        learned = dp_zero or learn_dp_zero(dp, t_s=t, gyro_rps=gyro_rps, acc_mps2=acc_mps2, gps_speed_mps=gps_speed_mps)
        zero, noise, n_still = learned.at(t), learned.noise_pa, learned.still_periods
        source = "still" if n_still else "none"
    else:
        zero, source = np.zeros(n), "none"
    corrected = dp - zero
    floor_pa = sigma_floor * noise if np.isfinite(noise) else 0.0
    floor = float(
        true_airspeed_mps(
            floor_pa,
            float(np.nanmedian(p)) if np.isfinite(p).any() else P0_PA,
            float(np.nanmedian(temp)) if np.isfinite(temp).any() else 15.0,
        )
    )
    v = floored_airspeed_mps(corrected, p, temp, floor_pa)
    v = np.where(np.isfinite(dp) & np.isfinite(p), v, np.nan)
    return Airspeed(v, corrected, zero, source, noise, floor, n_still)


def _mad_sigma(x: np.ndarray) -> float:
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


def _calm(periods: list, dp: np.ndarray) -> list:
    """The still periods whose dp is the sensor's zero, not wind on a parked pitot.

    Wind at a pitot facing it is never steady: gusts of 1 m/s on 5 m/s move dp by ~5 Pa,
    twenty times the SM5651's noise. A period whose spread is over twice the quietest
    period's (+0.2 Pa) is wind and is not used; the sensor's own zero drift (a few Pa over tens
    of kelvin) is slow and steady and is followed.
    """
    if len(periods) < 2:
        return periods
    return calm_of(periods, np.array([_mad_sigma(dp[p.start : p.stop]) for p in periods]))


def calm_of(periods: list, spread_pa: np.ndarray) -> list:
    """The periods whose dp spread (robust sigma) is within twice the quietest's + 0.2 Pa (`_calm`)."""
    keep = spread_pa <= 2.0 * float(spread_pa.min()) + 0.2
    return [p for p, k in zip(periods, keep) if k]


def moving_by_gps(t: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """True where the nearest fix (within GPS_NEAR_S) reports moving."""
    fix = np.flatnonzero(np.isfinite(speed))
    out = np.zeros(t.shape[0], dtype=bool)
    if fix.size == 0:
        return out
    tf = t[fix]
    j = np.clip(np.searchsorted(tf, t), 1, max(tf.size - 1, 1))
    prev = np.clip(j - 1, 0, tf.size - 1)
    nxt = np.clip(j, 0, tf.size - 1)
    nearest = np.where(np.abs(t - tf[prev]) <= np.abs(tf[nxt] - t), prev, nxt)
    close = np.abs(tf[nearest] - t) <= GPS_NEAR_S
    return close & (speed[fix][nearest] >= STILL_GPS_SPEED_MPS)


class CausalAltitude:
    """`altitude` sample by sample: the same ISA relation, referenced to the median sea-level
    pressure of the last `fixes` GPS fixes (the batch centres its median, which needs the future),
    the standard atmosphere before the first fix."""

    def __init__(self, fixes: int = 60):
        self._refs: collections.deque = collections.deque(maxlen=fixes)
        self.p_ref_pa = P0_PA

    def on_fix(self, pressure_pa: float, gps_alt_m: float) -> None:
        if math.isfinite(pressure_pa) and math.isfinite(gps_alt_m):
            self._refs.append(float(sea_level_pressure_pa(pressure_pa, gps_alt_m)))
            self.p_ref_pa = float(np.median(self._refs))

    def altitude_m(self, pressure_pa: float) -> float:
        if not math.isfinite(pressure_pa):
            return math.nan
        return float(pressure_altitude_m(pressure_pa, self.p_ref_pa))


class CausalAirspeed:
    """`airspeed` sample by sample: the same pitot relation and noise floor, the dp zero the median
    of the last `samples` readings taken at rest (the attitude filter's rest flag, and GPS, if any,
    under 0.5 m/s), none before the first rest."""

    def __init__(self, samples: int = 2000, sigma_floor: float = DP_SIGMA_FLOOR):
        self._rest_dp: collections.deque = collections.deque(maxlen=samples)
        self._sigma_floor = sigma_floor
        self.zero_pa = 0.0
        self.floor_pa = 0.0

    def update(
        self, dp_pa: float, pressure_pa: float, temp_c: float, *, at_rest: bool, gps_speed_mps: float = math.nan
    ) -> float:
        if not (math.isfinite(dp_pa) and math.isfinite(pressure_pa)):
            return math.nan
        if at_rest and not (gps_speed_mps >= STILL_GPS_SPEED_MPS):
            self._rest_dp.append(dp_pa)
            n = len(self._rest_dp)
            if n >= 10 and (n < 100 or n % 25 == 0):  # the median every quarter second of rest is plenty
                rest = np.asarray(self._rest_dp)
                self.zero_pa = float(np.median(rest))
                self.floor_pa = self._sigma_floor * _mad_sigma(rest)
        return floored_airspeed_of_one_mps(dp_pa - self.zero_pa, pressure_pa, temp_c, self.floor_pa)


def floored_airspeed_of_one_mps(dp_corrected_pa: float, pressure_pa: float, temp_c: float, floor_pa: float) -> float:
    """`floored_airspeed_mps` at `air_temperature_c(temp_c, pressure_pa)` for one sample, in plain
    floats: the live path calls it per record, where numpy's per-call cost on scalars (some 30-100
    µs a record on this machine) was most of the airspeed's time. Same formulas, same numbers
    (tests/fusion/test_airdata.py)."""
    if not pressure_pa > 0.0:  # outside the relation's domain: numpy's NaN rules decide
        temp = air_temperature_c(temp_c, pressure_pa)
        return float(floored_airspeed_mps(dp_corrected_pa, pressure_pa, temp, floor_pa))
    if dp_corrected_pa <= floor_pa:
        return 0.0
    if math.isfinite(temp_c):
        temp = temp_c
    else:
        alt_m = T0_K / LAPSE_K_PER_M * (1.0 - (pressure_pa / P0_PA) ** (1.0 / _EXP))
        temp = T0_K - LAPSE_K_PER_M * alt_m - KELVIN
    k = (GAMMA - 1.0) / GAMMA
    v2 = 2.0 / k * R_DRY * (temp + KELVIN) * math.expm1(k * math.log1p(max(dp_corrected_pa, 0.0) / pressure_pa))
    return math.sqrt(v2) if v2 > 0.0 else (v2 if v2 != v2 else 0.0)
