"""Fusion sample by sample, for live data: the attitude filter alone, and a board's records to fused rows.

`StreamingFusion` calls the same compiled `filter_step` as the batch forward pass, so on the same
input it gives the same numbers as `fuse(samples, smooth=False)` (tests/fusion/test_stream.py). It
has no smoother: live values are the forward filter's.

`LiveFuser` turns a live board's records, one at a time, into every column of FUSED_COLUMNS:
- conversion: each record exactly as `fusion.conversion.samples_from_segment` converts a dump (a
  one-record segment of the stream, the board's calibration applied);
- attitude: `StreamingFusion.for_board` (the board's noise figures, as `fuse_segment` uses), so
  roll/pitch are the numbers of `fuse(samples, smooth=False)` on the same samples
  (tests/fusion/test_live_fuser.py); true heading from the first fix's WMM declination; the GPS
  speed it is given is the speed along X with the barometric climb (`CausalSpeedAlongX`, as the
  batch), flying the pitot airspeed up to the previous record (the batch's airspeed is its own);
- altitude, airspeed, track: the causal entry points of fusion.airdata and fusion.track (the
  batch's formulas, without the future). One altitude reference per recording: until the first fix
  (at most `REFERENCE_WAIT_S`) the altitude is not given, rather than given on the standard
  atmosphere and then jumping by the QNH difference (90 m and more) at the fix; with no fix by
  then, the standard atmosphere for the whole run. A reference handed over from the session's
  previous run (`p_ref_pa`) is used from the first record;
- UTC: one clock per recording. The host's clock at the start until the first fix; a fix within
  `REFERENCE_WAIT_S` switches the run to GPS time (that fix's UTC minus its record time, held for
  the run: a running median would move utc back whenever the fix jitter changed it) for all its
  rows, the earlier ones included (`clock_decided`, `restamp`: the live stream holds them back
  from the store until then). With no fix by then the run keeps the host's clock; later fixes do
  not move it, so `utc_ms` never runs backwards (`clock()` says which clock was used).
"""

from __future__ import annotations

import math

import numpy as np

from fusion.attitude import (
    F_COURSE_USED,
    F_MAG_USED,
    F_REST,
    G0,
    FilterParams,
    covariance6,
    filter_step,
    new_state,
    paper_heading,
)
from fusion.calibration import Calibration
from fusion.columns import FUSED_COLUMNS
from fusion.live_chunk import REFERENCE_WAIT_S, LiveChunk
from fusion.live_kernel import LiveCounts
from fusion.stillness import RestNoise
from ingest import hardware as hw
from ingest.records import GPS_DTYPE

UTC_ROW = list(FUSED_COLUMNS).index("utc_ms")  # the row of the fused block LiveFuser fills
ATTITUDE_COLUMNS = ("roll_deg", "pitch_deg", "heading_deg", "roll_std_deg", "pitch_std_deg", "heading_std_deg")


class StreamingFusion:
    """Feed samples in time order with `update`; each call returns the attitude at that sample."""

    def __init__(
        self,
        params: FilterParams | None = None,
        *,
        declination_deg: float = 0.0,
        field_norm_ut: float = math.nan,
        field_dip_deg: float = math.nan,
    ):
        p = params or FilterParams()
        self._prm = p.record()
        # a gyro whose noise is not known (not a board's): its figure learnt where it stands still
        self.rest_noise = RestNoise(p.gyro_noise_density) if p.gyro_noise_from_rest else None
        self._st, self._P, self._work = new_state()
        self._mref = np.array([field_norm_ut, math.radians(field_dip_deg), math.radians(declination_deg)])
        self._t_prev: float | None = None
        self._has_mag = False  # or a course has set the heading: there is one to show
        self._course = np.full(2, np.nan)
        self.samples = 0

    @classmethod
    def for_board(cls, rate_hz: float, **kwargs) -> StreamingFusion:
        """A live mrec board: its datasheet noise figures at its record rate (FilterParams.for_board)."""
        return cls(FilterParams.for_board(rate_hz), **kwargs)

    def set_declination(self, declination_deg: float) -> None:
        """A live board gets its first GPS fix: heading becomes true from here on."""
        self._mref[2] = math.radians(declination_deg)

    def update(
        self,
        t_s: float,
        gyro_rps,
        acc_mps2,
        mag_ut=None,
        gps_speed_mps: float = math.nan,
        speed_is_ground: bool = True,
        course_deg: float = math.nan,
        ground_speed_mps: float = math.nan,
    ) -> dict:
        """One sample; gps_speed_mps is the speed along X at a fix (NaN between), speed_is_ground
        False when that speed is an airspeed (estimate()'s argument of the same name); course_deg
        and ground_speed_mps: the fix's course over ground and speed (NaN between fixes)."""
        t = float(t_s)
        if self._t_prev is not None and not t > self._t_prev:
            raise ValueError(f"sample time {t} is not after the previous one ({self._t_prev})")
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        w = np.asarray(gyro_rps, dtype=np.float64).reshape(3)
        acc = np.asarray(acc_mps2, dtype=np.float64).reshape(3)
        y = acc / G0
        m = np.full(3, np.nan) if mag_ut is None else np.asarray(mag_ut, dtype=np.float64).reshape(3)
        if np.isfinite(m).all():
            self._has_mag = True
        gps = float(gps_speed_mps) if gps_speed_mps is not None else math.nan
        ground = 1.0 if speed_is_ground else 0.0
        self._course[0] = math.radians(course_deg) if course_deg is not None else math.nan
        self._course[1] = ground_speed_mps if ground_speed_mps is not None else math.nan
        flags = filter_step(
            self._st, self._P, w, y, m, gps, ground, self._course, self._mref, dt, self._prm, self._work
        )
        if flags & F_COURSE_USED:
            self._has_mag = True
        if self.rest_noise is not None:
            for _, density in self.rest_noise.feed(np.array([t]), w, acc):  # from the next sample on
                self._prm["gyro_noise_density"][0] = density
        self._t_prev = t
        self.samples += 1
        return self._result(t, flags)

    def _result(self, t: float, flags: int) -> dict:
        st, P = self._st[0], self._P
        r = st.x[0:3]
        if not np.any(r != 0.0):
            nan = math.nan
            return dict(
                t_s=t,
                roll_deg=nan,
                pitch_deg=nan,
                heading_deg=nan,
                roll_std_deg=nan,
                pitch_std_deg=nan,
                heading_std_deg=nan,
                gyro_drift_dps=(nan, nan, nan),
                at_rest=False,
                flags=int(flags),
            )
        psi = paper_heading(r, st.n)
        r1, r2, r3 = float(r[0]), float(r[1]), float(r[2])
        den = max(r2 * r2 + r3 * r3, 1e-12)
        jg = np.array([0.0, r3 / den, -r2 / den])
        jt = np.array([1.0 / math.sqrt(max(1.0 - r1 * r1, 1e-12)), 0.0, 0.0])
        prr = covariance6(self._st, P)[:3, :3]
        heading = math.nan
        heading_std = math.nan
        if self._has_mag:
            heading = (-math.degrees(psi)) % 360.0
            heading_std = math.degrees(math.sqrt(max(st.heading_var, 0.0)))
        return dict(
            t_s=t,
            roll_deg=math.degrees(math.atan2(r2, r3)),
            pitch_deg=math.degrees(math.asin(min(1.0, max(-1.0, r1)))),
            heading_deg=heading,
            roll_std_deg=math.degrees(math.sqrt(max(float(jg @ prr @ jg), 0.0))),
            pitch_std_deg=math.degrees(math.sqrt(max(float(jt @ prr @ jt), 0.0))),
            heading_std_deg=heading_std,
            gyro_drift_dps=tuple(math.degrees(v) for v in st.x[3:6]),
            at_rest=bool(flags & F_REST),
            mag_used=bool(flags & F_MAG_USED),
            flags=int(flags),
        )


class LiveFuser:
    """A live board's records in, one fused row (every FUSED_COLUMNS key, and `at_fix`) per record out.

    `push_many` takes the records a session's worker has waited for together and fuses them as one
    chunk: the compiled conversion (`fusion.live_kernel`), then `fusion.live_chunk.LiveChunk` (the
    filter, air data and track in one compiled loop, the engine `mrec fuse --forward-only` runs
    too; the state carried from one call to the next), so a record costs what its share of a batch
    costs; `push` is a batch
    of one. The rows do not depend on how the records were batched (tests/fusion/test_live_fuser.py).
    """

    def __init__(
        self,
        *,
        board_serial: int,
        rate_hz: float,
        calibration: Calibration | None = None,
        calibration_id: int | None = None,
        start_utc_ms: int = 0,
        p_ref_pa: float | None = None,
    ):
        self.board_serial = int(board_serial)
        self.rate_hz = float(rate_hz)
        self.calibration = calibration if calibration is not None else Calibration.identity(self.board_serial)
        self.calibration_id = calibration_id
        self._counts = LiveCounts(self.calibration)  # the compiled conversion (fusion.live_kernel)
        self.start_utc_ms = int(start_utc_ms)
        # as fuse_segment() does for a dump: the board's noise figures at its rate
        self.engine = LiveChunk(FilterParams.for_board(self.rate_hz), p_ref_pa=p_ref_pa)
        self._t_prev = -math.inf
        self._utc_offset: float | None = None
        self.clock_source: str | None = None  # None until decided, then "gps" or "host"
        self._gps_minus_host_ms: float | None = None
        self._switched_at_t_s: float | None = None
        self.n = 0

    @property
    def altitude_reference(self) -> str | None:
        return self.engine.reference()

    @property
    def declination_deg(self) -> float | None:
        return self.engine.declination_deg

    def note_gap(self) -> None:
        """Records are missing before the next one; the filter integrates over the jump in t_s."""

    def push(self, t_s: float, rec: np.void, gps: np.void | None) -> dict:
        """The fused row of one record (and the GPS fix that arrived with it, if any)."""
        return self.push_many([float(t_s)], np.asarray(rec).reshape(1), [gps])[0]

    def push_many(self, t_s, records: np.ndarray, gps: list) -> list[dict]:
        """The fused rows of consecutive records (SENSOR_DTYPE) at their stream times `t_s`;
        gps[k]: the GPS record that goes with record k, or None."""
        out = self.push_columns(t_s, records, gps)
        names = list(out)
        return [dict(zip(names, values)) for values in zip(*(out[k].tolist() for k in names))]

    def push_columns(self, t_s, records: np.ndarray, gps: list) -> dict[str, np.ndarray]:
        """push_many's rows as columns: every FUSED_COLUMNS key (float64) and `at_fix` (bool),
        one entry per record; what the live worker sends and stores without a dict per row."""
        t = np.ascontiguousarray(np.asarray(t_s, dtype=np.float64).reshape(-1))  # one compiled signature
        n = t.shape[0]
        if n == 0:
            return {}
        previous = self._t_prev
        for time_s in t.tolist():  # plain floats: numpy's diff and all cost more for a few records
            if not time_s > previous:
                raise ValueError(f"live record at {time_s} s is not after the previous one")
            previous = time_s
        self._t_prev = previous
        si = self._counts.convert(records)  # the compiled conversion (fusion.live_kernel)
        at = [k for k, g in enumerate(gps) if g is not None]
        fixes = hw.gps_to_si(np.array([gps[k] for k in at], dtype=GPS_DTYPE)) if at else None
        block = self.engine.push(t, si, at, fixes)  # the compiled fusion (fusion.live_chunk)
        at_fix = np.zeros(n, dtype=bool)
        utc_events = []  # (record, GPS UTC) of the fixes with a time
        for j, k in enumerate(at):
            if math.isfinite(fixes["lat_deg"][j]) and math.isfinite(fixes["lon_deg"][j]):
                at_fix[k] = True
                if gps[k]["utc_ms"] > 0:
                    utc_events.append((k, int(gps[k]["utc_ms"])))
        self._utc_column(t, utc_events, block[UTC_ROW])
        out = dict(zip(FUSED_COLUMNS, block))
        out["at_fix"] = at_fix  # tells the page which are fixes
        self.n += n
        return out

    def _utc_column(self, t: np.ndarray, events: list[tuple[int, int]], utc: np.ndarray) -> None:
        """utc_ms of each row (into `utc`) on the run's clock as it stood when the row was made: the
        host's until a fix with UTC decides GPS time (or REFERENCE_WAIT_S passes without one)."""
        n = t.shape[0]
        a = 0
        for k, utc_ms in [*events, (n, 0)]:
            if k > a:
                self._decide_without_fix_from(t, a, k)
                utc[a:k] = self._utc(t[a:k])
                a = k
            if k < n:
                self._on_gps_time(float(t[k]), utc_ms)

    def _decide_without_fix_from(self, t: np.ndarray, a: int, b: int) -> None:
        """No fix in the first REFERENCE_WAIT_S: the host's clock for the rest of the run (switching
        later would make utc jump). Rows before the wait ends keep the undecided host clock."""
        if self.clock_source is None and t[b - 1] >= REFERENCE_WAIT_S:
            self.clock_source = "host"

    @property
    def p_ref_pa(self) -> float | None:
        """The sea-level pressure the altitude is referenced to, None until decided."""
        return self.engine.p_ref_pa

    def _on_gps_time(self, t_s: float, utc_ms: int) -> None:
        offset = utc_ms - t_s * 1000.0
        if self.start_utc_ms > 0 and self._gps_minus_host_ms is None:
            self._gps_minus_host_ms = offset - self.start_utc_ms
        if self.clock_source is None:  # one offset for the run: later fixes' jitter cannot move utc back
            self.clock_source, self._switched_at_t_s = "gps", t_s
            self._utc_offset = offset

    @property
    def clock_decided(self) -> bool:
        return self.clock_source is not None

    def restamp(self, t_s: np.ndarray) -> np.ndarray:
        """utc_ms of the records at t_s (an array) on the run's clock as decided now (for rows
        made before the decision)."""
        return np.asarray(self._utc(np.asarray(t_s, dtype=np.float64)), dtype=np.float64)

    def clock(self) -> dict:
        """Which clock the run's utc_ms is on, for its recording's report."""
        out: dict = {"source": self.clock_source or "host"}
        if self.clock_source == "gps":
            out["switched_at_t_s"] = self._switched_at_t_s
            out["applied"] = (
                "every row of the recording is on GPS time: the first fix's UTC minus its record "
                "time, added to each record's time, the rows before that fix included"
            )
            out["gps_offset_ms"] = round(self._utc_offset, 1)
        else:
            out["applied"] = "this host's clock at the start of the stream plus the record time"
        if self._gps_minus_host_ms is not None:
            out["gps_minus_host_ms"] = round(self._gps_minus_host_ms, 1)
        return out

    def _utc(self, t_s):
        """utc_ms at stream time(s) t_s on the run's clock (NaN with no clock at all)."""
        if self._utc_offset is not None:
            return self._utc_offset + np.asarray(t_s) * 1000.0
        if self.start_utc_ms > 0:
            return self.start_utc_ms + np.asarray(t_s) * 1000.0
        return np.full(np.shape(t_s), np.nan)
