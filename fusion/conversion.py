"""Raw segment -> calibrated `Samples`: what the backend and the live path feed to fusion.

Counts become nominal SI (`ingest.hardware`), then the board's calibration is applied. Each GPS
fix is placed at the sample whose tick it arrived at (NaN elsewhere, as `Samples` says). UTC per
sample comes from the GPS fixes where they carry UTC (the median offset between fix UTC and
sample tick, `Segment.utc_ms`), else from the board clock at the segment start, else it is
absent. A fix reaches the board some hundreds of ms after the instant its UTC names, so
GPS-anchored sample times are early by that latency; the board clock has whatever drift it had
since it was last set.
"""

from __future__ import annotations

import numpy as np

from fusion.calibration import Calibration
from fusion.samples import Samples
from ingest import hardware, record_counter
from ingest.records import Segment


def gps_sample_index(segment: Segment) -> np.ndarray:
    """For each GPS record, the index of the sensor record with its tick (-1 if none)."""
    if segment.gps.shape[0] == 0 or segment.sensors.shape[0] == 0:
        return np.full(segment.gps.shape[0], -1, dtype=np.int64)
    rel_s = record_counter.offset(segment.sensors["tick"], segment.start_tick)
    rel_g = record_counter.offset(segment.gps["tick"], segment.start_tick)
    idx = np.searchsorted(rel_s, rel_g)
    inside = (idx < rel_s.shape[0]) & (rel_g <= rel_s[-1])
    idx = np.where(inside, idx, -1)
    # a fix whose own tick is missing (a gap in the records) goes to the next record present
    return idx.astype(np.int64)


def samples_from_segment(segment: Segment, calibration: Calibration | None = None) -> Samples:
    """Calibrated SI samples of one segment; `calibration=None` uses the datasheet figures."""
    cal = calibration if calibration is not None else Calibration.identity(segment.board_serial)
    idx = gps_sample_index(segment)
    placed = idx >= 0
    utc_ms = None if segment.utc_source() == "none" else segment.utc_ms()
    # later fixes at the same sample win
    return calibrated_samples(
        segment.t_s(), cal.apply_counts(segment.sensors), segment.gps[placed], idx[placed], utc_ms
    )


GPS_FIELDS = (
    ("lat_deg", "lat_deg"),
    ("lon_deg", "lon_deg"),
    ("alt_m", "alt_m"),
    ("gps_speed_mps", "speed_mps"),
    ("gps_course_deg", "course_deg"),
)


def calibrated_samples(
    t_s: np.ndarray, si: dict[str, np.ndarray], gps: np.ndarray, at: np.ndarray, utc_ms: np.ndarray | None
) -> Samples:
    """Samples of calibrated sensor values `si` (Calibration.apply_counts), GPS_DTYPE records `gps`
    placed at the samples `at` (NaN elsewhere); the one place a dump's and a live batch's
    records become Samples."""
    n = t_s.shape[0]
    g = hardware.gps_to_si(gps) if gps.shape[0] else None  # most live batches hold no fix
    fields = {}
    for name, key in GPS_FIELDS:
        col = np.full(n, np.nan)
        if g is not None:
            col[at] = g[key]
        fields[name] = col
    return Samples(
        t_s=t_s,
        gyro_rps=si["gyro_rps"],
        acc_mps2=si["acc_mps2"],
        mag_ut=si["mag_ut"],
        pressure_pa=si["pressure_pa"],
        diff_pressure_pa=si["diff_pressure_pa"],
        temp_c=si["temp_c"],
        utc_ms=utc_ms,
        **fields,
    )
