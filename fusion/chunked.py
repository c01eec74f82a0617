"""Forward-only fusion of a long sample file chunk by chunk, in memory that does not grow with it.

`mrec fuse --csv --forward-only` reads, fuses and writes a chunk at a time (fusion.csv_io reads the
chunks). Which path, and why: the live filter's forward step, not the batch path over overlapping
windows. The batch path's air data and track look into the future (a centred median of the QNH,
interpolation to the next fix, the airspeed zero from every calm period of the file), so windows
of it could not give the same numbers as the whole file, and the smoother runs backwards over
every sample. The forward filter carries its state from one chunk to the next, so:

- attitude: the compiled forward pass (`fusion.estimation.forward_estimate`) over each chunk, its
  state and last sample time carried over. The chunking does not show in the numbers (the same
  file in chunks of any size gives the same output), and on a file without GPS the attitude is
  `fuse(samples, smooth=False)`'s to the last bit (tests/fusion/test_chunked.py);
- heading becomes true at the first fix (WMM declination from there on, as live: the batch path
  applies the first fix's declination from the first sample); the field's strength and dip are
  learnt by the filter;
- the speed along X the filter is given at fixes: `speed_along_x` over the samples of the last two
  seconds (it is causal, so the carried tail gives the batch's numbers); with a pitot, the airspeed
  it flies with is that of the samples before the fix, as live;
- altitude, airspeed, track: the causal counterparts the live path uses (`CausalAltitude`,
  `CausalAirspeed`, `CausalTrack`), with live's rule for the altitude reference: no altitude until
  the first fix, at most `REFERENCE_WAIT_S` after the first sample, the standard atmosphere
  for the whole file when no fix came by then.
"""

from __future__ import annotations

import math

import numpy as np

from fusion import geomag
from fusion.acceleration import SPEED_WINDOW_S, flying_at, speed_along_x
from fusion.airdata import P0_PA, CausalAirspeed, CausalAltitude, pressure_altitude_m
from fusion.attitude import F_REST, G0, FilterParams, new_state
from fusion.estimation import forward_estimate
from fusion.pipeline import attitude_columns
from fusion.samples import Samples
from fusion.track import CausalTrack

REFERENCE_WAIT_S = 5.0  # time to wait for a first fix before the host clock and the standard atmosphere hold
TAIL_S = 2.0 * SPEED_WINDOW_S  # what speed_along_x reads back from a fix
TRACK_COLUMNS = ("east_m", "north_m", "up_m", "lat_deg", "lon_deg", "speed_mps", "course_deg", "distance_m")


class ChunkedFusion:
    """Feed `Samples` chunks in time order to `push`; each returns that chunk's fused columns."""

    def __init__(
        self, params: FilterParams | None = None, *, p_ref_pa: float | None = None, hide_unknown_heading: bool = True
    ):
        """p_ref_pa: a sea-level pressure to reference the altitude to from the first sample (a live
        session's previous run); hide_unknown_heading: as the batch (False: as the live page)."""
        self._prm = (params or FilterParams()).record()
        self._hide_unknown_heading = hide_unknown_heading
        self._mag_seen = False  # the heading is given from the first full magnetometer reading on
        self._air_last = math.nan  # the airspeed of the sample before this chunk
        self._state = new_state()
        self._t_prev = math.nan
        self._t_first: float | None = None
        self._declination_rad: float | None = None
        self.altitude = CausalAltitude()
        self.altitude_reference: str | None = None  # None until the first fix or the wait decides it
        if p_ref_pa is not None:
            self.altitude.p_ref_pa = float(p_ref_pa)
            self.altitude_reference = "previous run's GPS reference"
        self.airspeed = CausalAirspeed()
        self._last_fix_speed_mps = math.nan  # the airspeed's zero is learnt only where the GPS says standing
        self.track = CausalTrack()
        self._tail = (np.empty(0), np.empty(0), np.empty(0))  # t_s, baro alt, airspeed of the last TAIL_S
        self.rows = 0

    @property
    def declination_deg(self) -> float | None:
        """The WMM declination heading was made true with from the first fix on (None before)."""
        return None if self._declination_rad is None else math.degrees(self._declination_rad)

    def push(self, s: Samples) -> dict[str, np.ndarray]:
        n = len(s)
        t = np.ascontiguousarray(s.t_s, dtype=np.float64)
        if n == 0:
            return {"t_s": t}
        if self._t_first is None:
            self._t_first = float(t[0])
        gyro = np.ascontiguousarray(s.gyro_rps, dtype=np.float64)
        y = np.ascontiguousarray(s.acc_mps2, dtype=np.float64) / G0
        has_mag = s.mag_ut is not None
        mag = np.ascontiguousarray(s.mag_ut, dtype=np.float64) if has_mag else np.full((n, 3), np.nan)
        nan = np.full(n, np.nan)
        lat = s.lat_deg if s.lat_deg is not None else nan
        lon = s.lon_deg if s.lon_deg is not None else nan
        fix = np.isfinite(lat) & np.isfinite(lon)
        p = s.pressure_pa if s.pressure_pa is not None else nan
        baro = pressure_altitude_m(p)
        mref = self._magnetic_reference(s, fix)
        has_pitot = s.pressure_pa is not None and s.diff_pressure_pa is not None
        gps_speed = s.gps_speed_mps if s.gps_speed_mps is not None else None

        if not has_pitot:  # nothing feeds back into the filter's input: the chunk in one pass
            speed_x = self._speed_x(t, gps_speed, baro, nan)
            est = forward_estimate(
                t, gyro, y, mag, self._gps_in(speed_x, n), np.ones(n), mref, self._prm, self._state, self._t_prev
            )  # no pitot: a fix's speed is always the GPS's over the ground
            air = nan
        else:  # the airspeed at rest needs the filter's rest flag, the filter at a fix the airspeed before it
            est, air = self._with_pitot(t, gyro, y, mag, gps_speed, baro, mref, s, fix)
        self._t_prev = float(t[-1])

        out: dict[str, np.ndarray] = {"t_s": t}
        out.update(attitude_columns(est, has_mag, self._hide_unknown_heading))
        if has_mag:
            seen = self._mag_seen | np.logical_or.accumulate(np.isfinite(mag).all(axis=1))
            self._mag_seen = bool(seen[-1])
            out["heading_deg"][~seen] = np.nan
            out["heading_std_deg"][~seen] = np.nan
        out["alt_m"] = self._altitude(t, p, s.alt_m, fix)
        out["airspeed_mps"] = air
        out.update(self._track(t, s, fix))
        if s.lat_deg is None and gps_speed is not None:
            out["speed_mps"] = np.asarray(gps_speed, dtype=np.float64)
        self.rows += n
        return out

    # ----- the filter's inputs ----------------------------------------------------------

    def _magnetic_reference(self, s: Samples, fix: np.ndarray) -> np.ndarray:
        """(norm, dip, declination) per sample: learnt field, the declination from the first fix on."""
        n = len(s)
        mref = np.tile(np.array([np.nan, np.nan, 0.0]), (n, 1))
        if self._declination_rad is None and fix.any():
            k = int(np.argmax(fix))
            alt = float(s.alt_m[k]) if s.alt_m is not None else math.nan
            utc_ms = int(s.utc_ms[k]) if s.utc_ms is not None and s.utc_ms[k] > 0 else 0  # 0: today
            field = geomag.field_at_fix(float(s.lat_deg[k]), float(s.lon_deg[k]), alt, utc_ms)
            if field is not None:
                self._declination_rad = math.radians(field.declination_deg)
                mref[k:, 2] = self._declination_rad
            return mref
        if self._declination_rad is not None:
            mref[:, 2] = self._declination_rad
        return mref

    def _speed_x(self, t, gps_speed, baro, air) -> np.ndarray | None:
        """speed_along_x over this chunk with the carried tail before it; the tail moves on."""
        tt, tb, ta = self._tail
        t_all = np.concatenate([tt, t])
        b_all = np.concatenate([tb, baro])
        a_all = np.concatenate([ta, air])
        keep = np.searchsorted(t_all, t_all[-1] - TAIL_S, side="right")
        self._tail = (t_all[keep:], b_all[keep:], a_all[keep:])
        if gps_speed is None or not np.isfinite(gps_speed).any():  # no fix here: nothing to compute
            return None
        v = np.concatenate([np.full(tt.shape[0], np.nan), np.asarray(gps_speed, dtype=np.float64)])
        a_in = a_all if np.isfinite(a_all).any() else None
        return speed_along_x(t_all, v, b_all, a_in)[tt.shape[0] :]

    @staticmethod
    def _gps_in(speed_x: np.ndarray | None, n: int) -> np.ndarray:
        return np.full(n, np.nan) if speed_x is None else np.ascontiguousarray(speed_x)

    def _with_pitot(self, t, gyro, y, mag, gps_speed, baro, mref, s: Samples, fix: np.ndarray):
        """The chunk in pieces that end before each fix: the filter over a piece, the airspeed of
        its samples (rest flag from the filter), then the fix's speed along X from them."""
        n = t.shape[0]
        temp = s.temp_c if s.temp_c is not None else np.full(n, np.nan)
        gs = np.asarray(gps_speed, dtype=np.float64) if gps_speed is not None else np.full(n, np.nan)
        cuts = [0] + [int(k) for k in np.flatnonzero(fix) if k > 0] + [n]
        parts, air = [], np.full(n, np.nan)
        for a, b in zip(cuts[:-1], cuts[1:]):
            if b <= a:
                continue
            v = np.full(b - a, np.nan)
            if gps_speed is not None and np.isfinite(gs[a]):
                v[0] = gs[a]  # only the first sample of a piece can be a fix
            # the airspeed the filter flies with at a sample is that of the sample before (as live)
            shifted = np.full(b - a, np.nan)
            shifted[0] = self._air_last
            sx = self._speed_x(t[a:b], v if gps_speed is not None else None, baro[a:b], shifted)
            if sx is not None and b - a > 1:
                sx[1:] = np.nan
            # flying (fusion.acceleration.flying_at over the airspeeds read back): the fix's speed
            # along X is the pitot's, which gives the filter no velocity difference (as in the batch)
            # (the filter reads it only at a fix: a piece without one needs no look back)
            if sx is not None and sx[0] == sx[0]:
                tail_t, _, tail_air = self._tail
                ground = (~flying_at(tail_t, tail_air)[-(b - a) :]).astype(np.float64)
            else:
                ground = np.ones(b - a)
            est = forward_estimate(
                t[a:b],
                gyro[a:b],
                y[a:b],
                mag[a:b],
                self._gps_in(sx, b - a),
                ground,
                mref[a:b],
                self._prm,
                self._state,
                self._t_prev,
            )
            self._t_prev = float(t[b - 1])
            rest = (est.flags & F_REST) != 0
            for k in range(a, b):
                if fix[k]:
                    self._last_fix_speed_mps = float(gs[k])
                air[k] = self.airspeed.update(
                    float(s.diff_pressure_pa[k]),
                    float(s.pressure_pa[k]),
                    float(temp[k]),
                    at_rest=bool(rest[k - a]),
                    gps_speed_mps=self._last_fix_speed_mps,
                )
            # the tail holds the shifted airspeeds now (unknown but the first when the piece was read)
            shifted[1:] = air[a : b - 1]
            self._air_last = float(air[b - 1])
            ta = self._tail[2]
            m = min(b - a, ta.shape[0])
            ta[ta.shape[0] - m :] = shifted[b - a - m :]
            parts.append(est)
        return _join(parts), air

    # ----- air data and track -----------------------------------------------------------

    def _altitude(self, t, p, gps_alt, fix) -> np.ndarray:
        """Altitude on live's reference rule; the reference moves only at fixes."""
        n = t.shape[0]
        out = np.full(n, np.nan)
        if not np.isfinite(p).any():
            return out
        p_ref = np.full(n, np.nan)
        if gps_alt is None:
            fixes = np.zeros(0, dtype=np.int64)
        else:
            fixes = np.flatnonzero(fix & np.isfinite(p) & np.isfinite(gps_alt))
        # piecewise constant between fixes: the reference before the chunk's first fix, then each fix's
        last = 0
        for k in fixes:
            self._fill_reference(p_ref, last, k, t)
            if self.altitude_reference != "standard atmosphere":  # decided for the whole run
                self.altitude.on_fix(float(p[k]), float(gps_alt[k]))
                self.altitude_reference = "GPS: median sea-level pressure of the last fixes"
            last = k
        self._fill_reference(p_ref, last, n, t)
        ok = np.isfinite(p_ref) & np.isfinite(p)
        out[ok] = pressure_altitude_m(p[ok], p_ref[ok])
        return out

    def _fill_reference(self, p_ref: np.ndarray, a: int, b: int, t: np.ndarray) -> None:
        if b <= a:
            return
        if self.altitude_reference is None:
            waited = t[a:b] - self._t_first >= REFERENCE_WAIT_S
            if not waited.any():
                return
            k = a + int(np.argmax(waited))
            self.altitude_reference, self.altitude.p_ref_pa = "standard atmosphere", P0_PA
            p_ref[k:b] = P0_PA
            return
        p_ref[a:b] = self.altitude.p_ref_pa

    def _track(self, t, s: Samples, fix: np.ndarray) -> dict[str, np.ndarray]:
        if s.lat_deg is None or s.lon_deg is None:
            return {}
        n = t.shape[0]
        nan = np.full(n, np.nan)
        cols = {c: nan.copy() for c in (*TRACK_COLUMNS, "gps_valid")}
        alt = s.alt_m if s.alt_m is not None else nan
        speed = s.gps_speed_mps if s.gps_speed_mps is not None else nan
        course = s.gps_course_deg if s.gps_course_deg is not None else nan
        for k in range(n):
            if fix[k]:
                self.track.on_fix(
                    float(t[k]),
                    float(s.lat_deg[k]),
                    float(s.lon_deg[k]),
                    float(alt[k]),
                    float(speed[k]),
                    float(course[k]),
                )
            row = self.track.at(float(t[k]), bool(fix[k]))
            for c, v in row.items():
                cols[c][k] = v
        return cols


def _join(parts: list):
    """One AttitudeEstimate of consecutive pieces."""
    from fusion.estimation import AttitudeEstimate

    if len(parts) == 1:
        return parts[0]
    return AttitudeEstimate(
        r=np.concatenate([e.r for e in parts]),
        gyro_drift_rps=np.concatenate([e.gyro_drift_rps for e in parts]),
        psi_rad=np.concatenate([e.psi_rad for e in parts]),
        p_rr=np.concatenate([e.p_rr for e in parts]),
        heading_var_rad2=np.concatenate([e.heading_var_rad2 for e in parts]),
        flags=np.concatenate([e.flags for e in parts]),
        smoothed=False,
    )
