"""Samples in SI units on the body axes: the one input every fusion entry point takes.

Raw board records (after calibration) and `mrec fuse --csv` files from any hardware both
become a `Samples`; fusion never sees counts. Body axes: X forward, Y left, Z up.
GPS fields are per sample, NaN between fixes (a fix is placed at the sample it arrived at).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Samples:
    t_s: np.ndarray  # (N,) seconds, strictly increasing
    gyro_rps: np.ndarray  # (N,3) angular rate, rad/s
    acc_mps2: np.ndarray  # (N,3) specific force, m/s^2 (+9.81 on Z when level and still)
    mag_ut: np.ndarray | None = None  # (N,3) magnetic field, microtesla
    pressure_pa: np.ndarray | None = None  # (N,) absolute static pressure
    diff_pressure_pa: np.ndarray | None = None  # (N,) pitot minus static
    temp_c: np.ndarray | None = None  # (N,) air/board temperature
    lat_deg: np.ndarray | None = None  # (N,) NaN where no fix at this sample
    lon_deg: np.ndarray | None = None
    alt_m: np.ndarray | None = None  # GPS altitude above mean sea level
    gps_speed_mps: np.ndarray | None = None
    gps_course_deg: np.ndarray | None = None  # clockwise from true north
    utc_ms: np.ndarray | None = None  # (N,) int64 UTC of each sample where known, else absent

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def rate_hz(self) -> float:
        if len(self) < 2:
            return 0.0
        return float((len(self) - 1) / (self.t_s[-1] - self.t_s[0]))


def concat_samples(parts: list[Samples]) -> Samples:
    """Consecutive Samples (the same fields present in each) as one."""
    if len(parts) == 1:
        return parts[0]
    first = parts[0]
    return Samples(
        **{
            f: (None if getattr(first, f) is None else np.concatenate([getattr(p, f) for p in parts]))
            for f in first.__dataclass_fields__
        }
    )


def slice_samples(s: Samples, start: int, stop: int) -> Samples:
    """Rows start:stop of every field (views, not copies)."""
    return Samples(
        **{f: (None if getattr(s, f) is None else getattr(s, f)[start:stop]) for f in s.__dataclass_fields__}
    )
