"""Forward-only fusion of a long sample file chunk by chunk, in memory that does not grow with it.

`mrec fuse --csv --forward-only` reads, fuses and writes a chunk at a time (fusion.csv_io reads the
chunks). Which path, and why: the live filter's forward step, not the batch path over overlapping
windows. The batch path's air data and track look into the future (a centred median of the QNH,
interpolation to the next fix, the airspeed zero from every calm period of the file), so windows
of it could not give the same numbers as the whole file, and the smoother runs backwards over
every sample. The forward filter carries its state from one chunk to the next.

`ChunkedFusion` is the file's way into the live session's engine (`fusion.live_chunk.LiveChunk`:
one compiled loop over the samples, Python only at GPS rows), so the live rules are written once:

- attitude: the filter's compiled step, its state carried over; the chunking does not show in the
  numbers (any chunk sizes give the same output), and on a file without GPS the attitude is
  `fuse(samples, smooth=False)`'s (tests/fusion/test_chunked.py);
- heading becomes true at the first fix (WMM declination from there on, as live: the batch path
  applies the first fix's declination from the first sample); the field's strength and dip are
  learnt by the filter; shown, as in the batch, only once its spread is under 90 deg;
- the speed along X the filter is given at every row with a GPS speed (`speed_along_x` over the
  samples of the last two seconds); with a pitot, flying, the airspeed of the samples before it;
- the gyro's noise density, which a CSV does not give: learnt where the samples stand still, as
  they come (`fusion.stillness.RestNoise`, `FilterParams.gyro_noise_from_rest`), changed at the same
  sample however the file is chunked; `gyro_noise_density` says the figure used;
- altitude, airspeed, track: live's causal rules (fusion.live_chunk: the altitude reference from the
  first fix, at most `REFERENCE_WAIT_S` after the first sample, else the standard atmosphere; the
  airspeed's zero learnt at rest where the GPS says standing; the track between fixes).
"""

from __future__ import annotations

import numpy as np

from fusion.attitude import FilterParams
from fusion.columns import FUSED_COLUMNS
from fusion.live_chunk import LiveChunk
from fusion.samples import Samples

ATTITUDE_COLUMNS = ("roll_deg", "pitch_deg", "heading_deg", "roll_std_deg", "pitch_std_deg", "heading_std_deg")
TRACK_COLUMNS = ("east_m", "north_m", "up_m", "lat_deg", "lon_deg", "speed_mps", "course_deg", "distance_m")
_ROW = {name: i for i, name in enumerate(FUSED_COLUMNS)}


class ChunkedFusion:
    """Feed `Samples` chunks in time order to `push`; each returns that chunk's fused columns."""

    def __init__(
        self, params: FilterParams | None = None, *, p_ref_pa: float | None = None, hide_unknown_heading: bool = True
    ):
        """p_ref_pa: a sea-level pressure to reference the altitude to from the first sample (a live
        session's previous run); hide_unknown_heading: as the batch (False: as the live page)."""
        self.engine = LiveChunk(params or FilterParams(), p_ref_pa=p_ref_pa, hide_unknown_heading=hide_unknown_heading)
        self.rows = 0

    @property
    def declination_deg(self) -> float | None:
        """The WMM declination heading was made true with from the first fix on (None before)."""
        return self.engine.declination_deg

    @property
    def gyro_noise_density(self) -> float:
        """The gyro's noise density (rad/s/sqrt(Hz)) the filter uses now (fusion.stillness.RestNoise:
        a CSV's gyro, `FilterParams.gyro_noise_from_rest`, is learnt where it stands still)."""
        return self.engine.gyro_noise_density

    @property
    def gyro_noise_raised_at_s(self) -> float | None:
        """The time after which the learnt figure first raised the given one (None: never)."""
        rest = self.engine.rest_noise
        return None if rest is None else rest.raised_at_s

    @property
    def altitude_reference(self) -> str | None:
        """What the altitude is referenced to (None until the first fix or the wait decides it)."""
        return self.engine.reference()

    def push(self, s: Samples) -> dict[str, np.ndarray]:
        n = len(s)
        t = np.ascontiguousarray(s.t_s, dtype=np.float64)
        if n == 0:
            return {"t_s": t}
        at, gps = _gps_rows(s)
        block = self.engine.push(t, _si(s), at, gps)
        out: dict[str, np.ndarray] = {"t_s": t}
        for name in (*ATTITUDE_COLUMNS, "alt_m", "airspeed_mps"):
            out[name] = block[_ROW[name]]
        if s.lat_deg is not None and s.lon_deg is not None:
            for name in (*TRACK_COLUMNS, "gps_valid"):
                out[name] = block[_ROW[name]]
        elif s.lat_deg is None and s.gps_speed_mps is not None:
            out["speed_mps"] = np.asarray(s.gps_speed_mps, dtype=np.float64)
        self.rows += n
        return out


def _vector(v: np.ndarray | None, n: int, width: int) -> np.ndarray:
    """A sensor's column(s) as the compiled loop reads them: contiguous float64, NaN when missing."""
    if v is None:
        return np.full((n, width) if width > 1 else n, np.nan)
    return np.ascontiguousarray(v, dtype=np.float64)


def _si(s: Samples) -> dict[str, np.ndarray]:
    n = len(s)
    return {
        "gyro_rps": _vector(s.gyro_rps, n, 3),
        "acc_mps2": _vector(s.acc_mps2, n, 3),
        "mag_ut": _vector(s.mag_ut, n, 3),
        "pressure_pa": _vector(s.pressure_pa, n, 1),
        "diff_pressure_pa": _vector(s.diff_pressure_pa, n, 1),
        "temp_c": _vector(s.temp_c, n, 1),
    }


def _gps_rows(s: Samples) -> tuple[list[int], dict[str, np.ndarray] | None]:
    """The rows with a position or a GPS speed, and their GPS fields (NaN where the file has none)."""
    n = len(s)
    nan = np.full(n, np.nan)
    lat = s.lat_deg if s.lat_deg is not None and s.lon_deg is not None else nan
    lon = s.lon_deg if s.lat_deg is not None and s.lon_deg is not None else nan
    speed = s.gps_speed_mps if s.gps_speed_mps is not None else nan
    rows = np.flatnonzero((np.isfinite(lat) & np.isfinite(lon)) | np.isfinite(speed))
    if rows.size == 0:
        return [], None
    fields = {
        "lat_deg": lat,
        "lon_deg": lon,
        "alt_m": s.alt_m if s.alt_m is not None else nan,
        "speed_mps": speed,
        "course_deg": s.gps_course_deg if s.gps_course_deg is not None else nan,
        "utc_ms": s.utc_ms if s.utc_ms is not None else np.zeros(n, dtype=np.int64),
    }
    return rows.tolist(), {k: np.asarray(v)[rows] for k, v in fields.items()}
