"""The forward fusion of a batch in one compiled call: filter, attitude columns, airspeed, altitude, track.

The one implementation of the live rules, for both of their users: a live session (fusion.stream,
records a few at a time) and `mrec fuse --csv --forward-only` (fusion.chunked, a file 65,536 rows at
a time). `LiveChunk` keeps the state in flat arrays and runs the per-sample work of a batch in
`fuse_piece`, one compiled loop: the filter's step (the compiled `_step` of the batch path), the
people's angles and their spreads (`fusion.pipeline.attitude_columns`' formulas: heading shown from
the first full magnetometer reading; with `hide_unknown_heading`, the batch's rule, only once its
spread is under HEADING_UNKNOWN_STD_DEG), the causal airspeed (`CausalAirspeed`'s rule: the median
of the last 2000 rest readings, by selection instead of a sort, learnt only where the last fix said
standing), the altitude on live's reference rule (the first fix's sea-level pressure, the standard
atmosphere when none came within REFERENCE_WAIT_S) and the track between fixes (`CausalTrack.at`).
It replaced a numpy engine (about 25 numpy calls a batch and a dict per sample for the track), whose
fixed cost per call was most of a live record's CPU (docs/benchmarks/live.md) and whose per-sample
Python loops were most of a forward-only file's fusion (docs/benchmarks/fusion.md).

What happens at a GPS row stays Python, once a fix (1 Hz): the speed along X the filter is given
where the row has a speed (`speed_along_x` and `flying_at` over the carried tail of 2 s: the
causal functions the batch uses), and where it has a position, the fix's WMM declination, the
altitude's sea-level reference and the track's fix. A batch is fused in pieces that start at its
GPS rows, so the numbers do not depend on the batching (tests/fusion/test_live_chunk.py,
tests/fusion/test_chunked.py). The static pressure must be positive where given (a count's always
is, the MPXA4115's transfer function; a CSV's is checked, fusion.csv_io), the domain of the
airspeed's relation.
"""

from __future__ import annotations

import math

import numpy as np

from fusion import geomag
from fusion.acceleration import SPEED_WINDOW_S, flying_at, speed_along_x
from fusion.airdata import (
    _EXP,
    DP_SIGMA_FLOOR,
    GAMMA,
    KELVIN,
    LAPSE_K_PER_M,
    P0_PA,
    R_DRY,
    STILL_GPS_SPEED_MPS,
    T0_K,
    CausalAltitude,
    pressure_altitude_m,
)
from fusion.attitude import F_COURSE_USED, F_REST, G0, FilterParams, _step, new_state, paper_heading, tilt_rr
from fusion.columns import FUSED_COLUMNS
from fusion.jit import NUMBA_ENABLED, jit
from fusion.pipeline import HEADING_UNKNOWN_STD_DEG
from fusion.stillness import RestNoise
from fusion.track import MAX_GAP_S, WGS84_A_M, WGS84_E2, CausalTrack

REFERENCE_WAIT_S = 5.0  # time to wait for a first fix before the host clock and the standard atmosphere hold
TAIL_S = 2.0 * SPEED_WINDOW_S  # what speed_along_x reads back from a fix

# the output block's rows: FUSED_COLUMNS in their order (rows 0-1, t_s and utc_ms, are the caller's)
_ROW = {name: i for i, name in enumerate(FUSED_COLUMNS)}
ROLL, PITCH, HEADING = _ROW["roll_deg"], _ROW["pitch_deg"], _ROW["heading_deg"]
ROLL_STD, PITCH_STD, HEADING_STD = _ROW["roll_std_deg"], _ROW["pitch_std_deg"], _ROW["heading_std_deg"]
ALT, AIRSPEED = _ROW["alt_m"], _ROW["airspeed_mps"]
LAT, LON, EAST, NORTH, UP = _ROW["lat_deg"], _ROW["lon_deg"], _ROW["east_m"], _ROW["north_m"], _ROW["up_m"]
SPEED, COURSE, DISTANCE, GPS_VALID = _ROW["speed_mps"], _ROW["course_deg"], _ROW["distance_m"], _ROW["gps_valid"]
GYRO, ACC, MAG = _ROW["gyro_x_dps"], _ROW["acc_x_mps2"], _ROW["mag_x_ut"]  # x; y and z follow
PRESSURE, DIFF_PRESSURE, TEMP = _ROW["pressure_pa"], _ROW["diff_pressure_pa"], _ROW["temp_c"]
T_S = _ROW["t_s"]
TRACK_ROWS = (LAT, LON, EAST, NORTH, UP, SPEED, COURSE, DISTANCE, GPS_VALID)
REST_SAMPLES = 2000  # CausalAirspeed's window of rest readings

# the carried state's slots (one float64 array)
S_T_PREV = 0  # time of the last sample fused, NaN before the first
S_T_FIRST = 1  # time of the first sample
S_AIR_LAST = 2  # the airspeed of the last sample fused
S_LAST_FIX_SPEED = 3  # the GPS speed of the last fix (the airspeed's zero is learnt standing only)
S_ZERO = 4  # the dp zero, Pa
S_FLOOR = 5  # the dp noise floor, Pa
S_REST_N = 6  # rest readings held (at most REST_SAMPLES)
S_REST_HEAD = 7  # where the next rest reading goes in the ring
S_REF = 8  # the altitude reference: REF_NONE, REF_STANDARD or REF_SET (GPS, or the previous run's)
S_P_REF = 9  # its sea-level pressure, Pa
S_MAG_SEEN = 10  # 1 once a heading source came: a full magnetometer reading, or a course used
S_TAIL_N = 11  # samples in the carried tail
S_HAS_FIX = 12  # 1 once the track has a fix; the last fix's fields follow
S_FIX_T, S_FIX_E, S_FIX_N, S_FIX_U, S_FIX_VE, S_FIX_VN = 13, 14, 15, 16, 17, 18
S_FIX_SPEED, S_FIX_COURSE, S_FIX_LAT, S_FIX_LON, S_DISTANCE = 19, 20, 21, 22, 23
STATE_SLOTS = 24
REF_NONE, REF_STANDARD, REF_SET = 0.0, 1.0, 2.0

_RAD_TO_DEG = 180.0 / math.pi  # numpy's rad2deg and degrees multiply by this
_T0_OVER_L = T0_K / LAPSE_K_PER_M
_INV_EXP = 1.0 / _EXP
_K_AIR = (GAMMA - 1.0) / GAMMA


@jit
def _max0(v):
    """np.maximum(v, 0.0): NaN stays NaN."""
    return v if (v >= 0.0 or v != v) else 0.0


@jit
def _median_of(buf, n, scratch):
    """np.median of buf[:n] (n >= 1) by selection in scratch: the middle element, or the mean of the two."""
    for i in range(n):
        scratch[i] = buf[i]
    half = n // 2
    hi = _select(scratch, n, half)
    if n % 2 == 1:
        return hi
    lo = scratch[0]
    for i in range(1, half):  # after selection the elements before `half` are all <= it: their max
        if scratch[i] > lo:
            lo = scratch[i]
    return (lo + hi) / 2.0


@jit
def _select(a, n, k):
    """The k-th smallest of a[:n] (Hoare's quickselect, in place; a[:k] <= a[k] <= a[k+1:n] after)."""
    left, right = 0, n - 1
    while right > left:
        pivot = a[(left + right) // 2]
        i, j = left, right
        while i <= j:
            while a[i] < pivot:
                i += 1
            while a[j] > pivot:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i += 1
                j -= 1
        if k <= j:
            right = j
        elif k >= i:
            left = i
        else:
            break
    return a[k]


@jit
def _airspeed_of_one(dp_corrected_pa, pressure_pa, temp_c, floor_pa):
    """fusion.airdata.floored_airspeed_of_one_mps for a positive pressure, the same operations."""
    if dp_corrected_pa <= floor_pa:
        return 0.0
    if math.isfinite(temp_c):
        temp = temp_c
    else:
        alt_m = _T0_OVER_L * (1.0 - (pressure_pa / P0_PA) ** _INV_EXP)
        temp = T0_K - LAPSE_K_PER_M * alt_m - KELVIN
    ratio = (dp_corrected_pa if not (0.0 > dp_corrected_pa) else 0.0) / pressure_pa + 1.0
    v2 = 2.0 / _K_AIR * R_DRY * (temp + KELVIN) * (ratio**_K_AIR - 1.0)
    if v2 > 0.0:
        return math.sqrt(v2)
    return v2 if v2 != v2 else 0.0


@jit
def fuse_piece(
    t,
    a,
    b,
    gps0,
    ground0,
    fix0,
    course0,
    course_mps0,
    gyro,
    acc,
    mag,
    pressure,
    dp,
    temp,
    out,
    st,
    P,
    work,
    prm,
    mref,
    y_g,
    state,
    tail,
    ring,
    scratch,
    hide_unknown_heading,
):
    """Samples a..b-1 of a batch (converted: fusion.live_kernel) into out[:, a:b] (FUSED_COLUMNS' rows but utc_ms).

    gps0, ground0: the filter's speed along X and its kind at sample a (NaN, 1.0 when a is no
    fix); course0, course_mps0: the course over ground (rad) and ground speed of a fix at sample
    a (NaN otherwise); fix0: sample a is a fix (its Python part done: the state's reference, track, last fix
    speed are set). state: the STATE_SLOTS array; tail (3, capacity): t, barometric altitude and
    the previous sample's airspeed of the last TAIL_S (capacity >= held + b - a); ring: the rest
    readings; scratch: REST_SAMPLES floats; y_g (1, 3): the specific force in g;
    hide_unknown_heading: no heading where its spread is over HEADING_UNKNOWN_STD_DEG (the batch's
    and the CSV's rule, fusion.pipeline.attitude_columns; the live page shows it).
    """
    s = st[0]
    p = prm[0]
    wk = work[0]
    x = s.x
    yk = y_g[0]
    m_ref = mref[0]
    air_prev = state[S_AIR_LAST]
    held = int(state[S_TAIL_N])
    for k in range(a, b):
        if k > a:
            dt = t[k] - t[k - 1]
        elif state[S_T_PREV] == state[S_T_PREV]:
            dt = t[k] - state[S_T_PREV]
        else:
            dt = 0.0
        for i in range(3):
            yk[i] = acc[k, i] / G0
        gps = gps0 if k == a else math.nan
        ground = ground0 if k == a else 1.0
        crs, crs_mps = (course0, course_mps0) if k == a else (math.nan, math.nan)
        flags = _step(s, P, gyro[k], yk, mag[k], gps, ground, crs, crs_mps, m_ref, dt, p, wk)

        # attitude columns (fusion.pipeline.attitude_columns, fusion.euler)
        r0, r1, r2 = x[0], x[1], x[2]
        seen = state[S_MAG_SEEN] != 0.0
        if not seen and (
            (flags & F_COURSE_USED) != 0
            or (math.isfinite(mag[k, 0]) and math.isfinite(mag[k, 1]) and math.isfinite(mag[k, 2]))
        ):
            seen = True
            state[S_MAG_SEEN] = 1.0
        heading_std = math.sqrt(_max0(s.heading_var)) * _RAD_TO_DEG
        if r0 == 0.0 and r1 == 0.0 and r2 == 0.0:  # not initialised: no attitude
            out[ROLL, k] = out[PITCH, k] = out[HEADING, k] = out[ROLL_STD, k] = out[PITCH_STD, k] = math.nan
        else:
            out[ROLL, k] = math.atan2(r1, r2) * _RAD_TO_DEG
            out[PITCH, k] = -(-math.asin(min(max(r0, -1.0), 1.0)) * _RAD_TO_DEG)
            out[HEADING, k] = (-(paper_heading(x[0:3], s.n) * _RAD_TO_DEG)) % 360.0
            den = r1 * r1 + r2 * r2
            den = den if (den >= 1e-12 or den != den) else 1e-12
            ga, gb = r2 / den, r1 / den
            e = s.e  # P_rr = E P_tt E^T (fusion.attitude.tilt_rr)
            p12 = tilt_rr(e, P, 1, 2)
            var_g = ga * ga * tilt_rr(e, P, 1, 1) - ga * gb * (p12 + p12) + gb * gb * tilt_rr(e, P, 2, 2)
            tilt = 1.0 - r0 * r0
            tilt = tilt if (tilt >= 1e-12 or tilt != tilt) else 1e-12
            out[ROLL_STD, k] = math.sqrt(_max0(var_g)) * _RAD_TO_DEG
            out[PITCH_STD, k] = math.sqrt(_max0(tilt_rr(e, P, 0, 0) / tilt)) * _RAD_TO_DEG
        out[HEADING_STD, k] = heading_std
        if hide_unknown_heading and not (heading_std <= HEADING_UNKNOWN_STD_DEG):
            out[HEADING, k] = math.nan
        if not seen:
            out[HEADING, k] = math.nan
            out[HEADING_STD, k] = math.nan

        # airspeed (CausalAirspeed.update, at rest by the filter's flag)
        dpk, pk = dp[k], pressure[k]
        if not (math.isfinite(dpk) and math.isfinite(pk)):
            air = math.nan
        else:
            if (flags & F_REST) != 0 and not (state[S_LAST_FIX_SPEED] >= STILL_GPS_SPEED_MPS):
                head = int(state[S_REST_HEAD])
                ring[head] = dpk
                state[S_REST_HEAD] = (head + 1) % REST_SAMPLES
                n = min(int(state[S_REST_N]) + 1, REST_SAMPLES)
                state[S_REST_N] = n
                if n >= 10 and (n < 100 or n % 25 == 0):
                    zero = _median_of(ring, n, scratch)
                    for i in range(n):
                        scratch[i] = abs(ring[i] - zero)
                    state[S_ZERO] = zero
                    state[S_FLOOR] = DP_SIGMA_FLOOR * (1.4826 * _median_of(scratch, n, scratch))
            air = _airspeed_of_one(dpk - state[S_ZERO], pk, temp[k], state[S_FLOOR])
        out[AIRSPEED, k] = air

        # the tail speed_along_x reads back at the next fix: this sample, the airspeed before it
        baro = _T0_OVER_L * (1.0 - (pk / P0_PA) ** _INV_EXP)
        tail[0, held], tail[1, held], tail[2, held] = t[k], baro, air_prev
        held += 1
        air_prev = air

        # altitude on live's reference rule (the reference itself moves at fixes: LiveChunk._at_fix)
        if state[S_REF] == REF_NONE and t[k] - state[S_T_FIRST] >= REFERENCE_WAIT_S:
            state[S_REF], state[S_P_REF] = REF_STANDARD, P0_PA
        if state[S_REF] == REF_NONE or not math.isfinite(pk):
            out[ALT, k] = math.nan
        else:
            out[ALT, k] = _T0_OVER_L * (1.0 - (pk / state[S_P_REF]) ** _INV_EXP)

        # track (CausalTrack.at)
        _track_at(out, k, t[k], fix0 and k == a, state)

        for i in range(3):
            out[GYRO + i, k] = gyro[k, i] * _RAD_TO_DEG
            out[ACC + i, k] = acc[k, i]
            out[MAG + i, k] = mag[k, i]
        out[PRESSURE, k], out[DIFF_PRESSURE, k], out[TEMP, k] = pk, dpk, temp[k]
        out[T_S, k] = t[k]

    # the tail keeps what lies within TAIL_S of its newest sample (what LiveChunk._speed_at reads back)
    keep = 0
    while keep < held and not (tail[0, keep] > tail[0, held - 1] - TAIL_S):
        keep += 1
    if keep > 0:
        for i in range(held - keep):
            tail[0, i], tail[1, i], tail[2, i] = tail[0, keep + i], tail[1, keep + i], tail[2, keep + i]
    state[S_TAIL_N] = held - keep
    state[S_AIR_LAST] = air_prev
    state[S_T_PREV] = t[b - 1]


@jit
def _track_at(out, j, t_s, at_fix, state):
    if state[S_HAS_FIX] == 0.0:
        for i in TRACK_ROWS:
            out[i, j] = math.nan
        return
    dt = t_s - state[S_FIX_T]
    if at_fix or dt <= MAX_GAP_S:
        valid, speed, course = 1.0, state[S_FIX_SPEED], state[S_FIX_COURSE]
    else:  # an outage: held where the last fix's velocity took it
        dt, valid, speed, course = MAX_GAP_S, 0.0, math.nan, math.nan
    e = state[S_FIX_E] + state[S_FIX_VE] * dt
    n = state[S_FIX_N] + state[S_FIX_VN] * dt
    lat, lon = state[S_FIX_LAT], state[S_FIX_LON]
    if not at_fix:  # fusion.track._step_geodetic
        de, dn = e - state[S_FIX_E], n - state[S_FIX_N]
        sl = math.sin(math.radians(lat))
        w = math.sqrt(1.0 - WGS84_E2 * sl * sl)
        meridian = WGS84_A_M * (1.0 - WGS84_E2) / (w * w * w)
        normal = WGS84_A_M / w
        lat, lon = (
            lat + math.degrees(dn / meridian),
            lon + math.degrees(de / (normal * max(math.cos(math.radians(lat)), 1e-6))),
        )
    out[EAST, j], out[NORTH, j], out[UP, j] = e, n, state[S_FIX_U]
    out[LAT, j], out[LON, j] = lat, lon
    out[SPEED, j], out[COURSE, j], out[DISTANCE, j], out[GPS_VALID, j] = speed, course, state[S_DISTANCE], valid


class LiveChunk:
    """One stream's forward fusion state (a live board's, or a sample file's read in chunks by
    fusion.chunked); `push` fuses the next batch of samples in time order."""

    def __init__(self, params: FilterParams, *, p_ref_pa: float | None = None, hide_unknown_heading: bool = False):
        """p_ref_pa: a sea-level pressure to reference the altitude to from the first sample (a live
        session's previous run); hide_unknown_heading: the batch's heading rule (False: the live page's)."""
        self._prm = params.record()
        # a figure not known (a CSV's gyro) is learnt where the samples stand still, as they come
        self.rest_noise = RestNoise(params.gyro_noise_density) if params.gyro_noise_from_rest else None
        self._noise_changes: list[tuple[int, float]] = []  # this batch's (sample, density), fusion.stillness
        self._hide_unknown_heading = bool(hide_unknown_heading)
        self._st, self._P, self._work = new_state()
        if NUMBA_ENABLED:  # the compiled code reads fields itself: plain arrays type faster than recarrays
            self._prm, self._st, self._work = (r.view(np.ndarray) for r in (self._prm, self._st, self._work))
        self.state = np.zeros(STATE_SLOTS)
        self.state[[S_T_PREV, S_AIR_LAST, S_LAST_FIX_SPEED]] = math.nan
        self._mref = np.array([[math.nan, math.nan, 0.0]])
        self._course = (math.nan, math.nan)  # the course and ground speed of the piece's first sample
        self._y = np.zeros((1, 3))
        self._tail = np.empty((3, 512))
        self._ring = np.zeros(REST_SAMPLES)
        self._scratch = np.empty(REST_SAMPLES)
        self.altitude = CausalAltitude()  # its median of the fixes' sea-level pressures (at fixes)
        self.altitude_reference: str | None = None
        if p_ref_pa is not None:
            self.altitude.p_ref_pa = float(p_ref_pa)
            self.altitude_reference = "previous run's GPS reference"
            self.state[S_REF], self.state[S_P_REF] = REF_SET, float(p_ref_pa)
        self.track = CausalTrack()
        self._declination_rad: float | None = None
        self._started = False

    @property
    def declination_deg(self) -> float | None:
        return None if self._declination_rad is None else math.degrees(self._declination_rad)

    @property
    def gyro_noise_density(self) -> float:
        """The gyro's noise density (rad/s/sqrt(Hz)) the filter uses now: as given, or learnt at rest."""
        return float(self._prm["gyro_noise_density"][0])

    def push(self, t: np.ndarray, si: dict[str, np.ndarray], at: list[int], gps: dict[str, np.ndarray] | None):
        """The fused block (len(FUSED_COLUMNS), n) of a batch (row 1, utc_ms, left to the caller).

        t: its times; si: its SI values as float64 arrays, NaN where a sensor is missing
        (fusion.live_kernel.LiveCounts.convert's keys: gyro_rps, acc_mps2, mag_ut (n, 3),
        pressure_pa, diff_pressure_pa, temp_c (n,)); at: the indices of its GPS rows and gps their
        fields (`hardware.gps_to_si`'s lat_deg, lon_deg, alt_m, speed_mps, course_deg, utc_ms;
        None without one). A GPS row is a fix where it has a position (track, altitude reference,
        declination, the airspeed's standing rule) and gives the filter its speed where it has one.
        """
        n = t.shape[0]
        if not self._started:
            self._started = True
            self.state[S_T_FIRST] = t[0]
        out = np.empty((len(FUSED_COLUMNS), n))
        if self.rest_noise is not None:
            self._noise_changes = self.rest_noise.feed(t, si["gyro_rps"], si["acc_mps2"])
        events = [k for j, k in enumerate(at) if gps is not None and (_is_fix(gps, j) or _has_speed(gps, j))]
        if self._tail.shape[1] < int(self.state[S_TAIL_N]) + n:  # room for the batch beside the tail
            grown = np.empty((3, 2 * (int(self.state[S_TAIL_N]) + n)))
            grown[:, : self._tail.shape[1]] = self._tail
            self._tail = grown
        if not events:
            self._fuse(t, 0, n, math.nan, 1.0, False, si, out)
            self._set_gyro_noise(n)
            return out
        row = {k: j for j, k in enumerate(at)}
        fixes = [k for k in events if _is_fix(gps, row[k])]
        if fixes and self._declination_rad is None:  # the first fix of a batch tries the WMM
            self._declination_at(gps, row[fixes[0]])
        cuts = [0] + [k for k in events if k > 0] + [n]
        for a, b in zip(cuts[:-1], cuts[1:]):
            if a not in row or not (_is_fix(gps, row[a]) or _has_speed(gps, row[a])):
                self._fuse(t, a, b, math.nan, 1.0, False, si, out)
                continue
            gps0, ground0 = self._speed_at(t, a, b, si, float(gps["speed_mps"][row[a]]))
            fix0 = _is_fix(gps, row[a])
            if fix0:  # the course over ground is the fix's (fusion.heading.course_rows' rule)
                self._course = math.radians(float(gps["course_deg"][row[a]])), float(gps["speed_mps"][row[a]])
            if fix0:
                if self._declination_rad is not None:
                    self._mref[0, 2] = self._declination_rad
                self._at_fix(t, a, si, gps, row[a])
            self._fuse(t, a, b, gps0, ground0, fix0, si, out)
            self._course = (math.nan, math.nan)
        self._set_gyro_noise(n)
        return out

    def _set_gyro_noise(self, upto: int) -> None:
        """The gyro's noise figure (fusion.stillness.RestNoise) as it holds from sample `upto` on."""
        while self._noise_changes and self._noise_changes[0][0] <= upto:
            self._prm["gyro_noise_density"][0] = self._noise_changes.pop(0)[1]

    def _fuse(self, t, a, b, gps0, ground0, fix0, si, out):
        """Samples a..b-1, cut where the gyro's learnt noise figure changes (the filter reads it each step)."""
        self._set_gyro_noise(a)
        while self._noise_changes and self._noise_changes[0][0] < b:
            cut = self._noise_changes[0][0]
            self._fuse_piece(t, a, cut, gps0, ground0, fix0, si, out)
            self._set_gyro_noise(cut)
            a, gps0, ground0, fix0 = cut, math.nan, 1.0, False
            self._course = (math.nan, math.nan)  # the fix's course was its first sample's, in the piece before
        self._fuse_piece(t, a, b, gps0, ground0, fix0, si, out)

    def _fuse_piece(self, t, a, b, gps0, ground0, fix0, si, out):
        fuse_piece(
            t,
            a,
            b,
            gps0,
            ground0,
            fix0,
            *self._course,
            si["gyro_rps"],
            si["acc_mps2"],
            si["mag_ut"],
            si["pressure_pa"],
            si["diff_pressure_pa"],
            si["temp_c"],
            out,
            self._st,
            self._P,
            self._work,
            self._prm,
            self._mref,
            self._y,
            self.state,
            self._tail,
            self._ring,
            self._scratch,
            self._hide_unknown_heading,
        )

    def _declination_at(self, gps, j: int) -> None:
        alt = float(gps["alt_m"][j])
        utc_ms = int(gps["utc_ms"][j]) if gps["utc_ms"][j] > 0 else 0  # 0: today
        field = geomag.field_at_fix(float(gps["lat_deg"][j]), float(gps["lon_deg"][j]), alt, utc_ms)
        if field is not None:
            self._declination_rad = math.radians(field.declination_deg)

    def _speed_at(self, t, a: int, b: int, si, speed: float) -> tuple[float, float]:
        """The filter's speed along X at sample a (its piece ends at b) and whether it is over the
        ground: `speed_along_x` and `flying_at` over the carried tail and the piece (NaN, 1.0
        without a speed)."""
        if not math.isfinite(speed):
            return math.nan, 1.0
        st = self.state
        held = int(st[S_TAIL_N])
        tt = self._tail[0, :held]
        t_all = np.concatenate([tt, t[a:b]])
        b_all = np.concatenate([self._tail[1, :held], pressure_altitude_m(si["pressure_pa"][a:b])])
        a_all = np.concatenate([self._tail[2, :held], [st[S_AIR_LAST]], np.full(b - a - 1, np.nan)])
        v = np.full(held + b - a, np.nan)
        v[held] = speed
        a_in = a_all if np.isfinite(a_all).any() else None
        gps0 = float(speed_along_x(t_all, v, b_all, a_in)[held])
        ground0 = 1.0
        if gps0 == gps0:  # flying_at the fix over the tail as it is kept (all of it if the piece is longer)
            keep = min(held, int(np.searchsorted(t_all, t_all[-1] - TAIL_S, side="right")))
            ground0 = 0.0 if flying_at(t_all[keep:], a_all[keep:])[held - keep] else 1.0
        return gps0, ground0

    def _at_fix(self, t, a: int, si, gps, j: int) -> None:
        """The Python part of a fix at sample a: the airspeed's standing rule, the altitude's
        reference, the track's fix."""
        st = self.state
        speed = float(gps["speed_mps"][j])
        st[S_LAST_FIX_SPEED] = speed
        p, alt = float(si["pressure_pa"][a]), float(gps["alt_m"][j])
        if math.isfinite(p) and math.isfinite(alt):
            if st[S_REF] != REF_STANDARD:
                self.altitude.on_fix(p, alt)
                self.altitude_reference = "GPS: median sea-level pressure of the last fixes"
                st[S_REF], st[S_P_REF] = REF_SET, self.altitude.p_ref_pa
        if st[S_REF] == REF_STANDARD and self.altitude_reference is None:
            self.altitude_reference = "standard atmosphere"
        self.track.on_fix(
            float(t[a]),
            float(gps["lat_deg"][j]),
            float(gps["lon_deg"][j]),
            alt,
            speed,
            float(gps["course_deg"][j]),
        )
        f = self.track._fix
        st[S_HAS_FIX] = 1.0
        st[S_FIX_T], st[S_FIX_E], st[S_FIX_N], st[S_FIX_U] = f["t"], f["east"], f["north"], f["up"]
        st[S_FIX_VE], st[S_FIX_VN], st[S_FIX_SPEED], st[S_FIX_COURSE] = f["ve"], f["vn"], f["speed"], f["course"]
        st[S_FIX_LAT], st[S_FIX_LON], st[S_DISTANCE] = f["lat"], f["lon"], self.track.distance_m

    def reference(self) -> str | None:
        """The altitude reference's description (None until decided)."""
        if self.state[S_REF] == REF_STANDARD:
            self.altitude_reference = "standard atmosphere"
        return self.altitude_reference

    @property
    def p_ref_pa(self) -> float | None:
        return float(self.state[S_P_REF]) if self.reference() is not None else None


def _is_fix(gps: dict[str, np.ndarray], j: int) -> bool:
    return math.isfinite(gps["lat_deg"][j]) and math.isfinite(gps["lon_deg"][j])


def _has_speed(gps: dict[str, np.ndarray], j: int) -> bool:
    return math.isfinite(gps["speed_mps"][j])
