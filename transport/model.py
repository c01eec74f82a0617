"""What the detectors read: a recording's fused columns per segment, plus its high-rate windows.

A `TripSegment` is one triggered recording as fusion left it (the columns of
fusion/columns.py, `t_s` since the segment start) with what only the raw records know: the
board's record flags (a saturated accelerometer, the trigger record), the board-wide tick of
its first record (ticks never reset between segments, so they place segments on one clock)
and the trigger reason. An `AccelWindow` is acceleration at a rate that resolves a shock: an
event burst of a format-2 dump, or a whole CSV from another logger at 100 Hz to 5 kHz.

Nothing here parses bytes or fuses: transport.sources builds these from ingest's segments
and fusion's results, and the store/API side can build them from stored columns.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

G0_MPS2 = 9.80665


@dataclass
class AccelWindow:
    """Acceleration (and rate) at a shock-resolving rate, on the trip's clock.

    `saturated` marks the samples of an axis that sat at the part's range (a clipped reading
    is a lower bound of the true one); `acc_range_mps2` is that range per axis, None when the
    logger's range is unknown and nothing was seen clipped.
    """

    t_s: np.ndarray  # (N,) seconds on the trip clock (set by transport.trip; segment time before)
    acc_mps2: np.ndarray  # (N,3) specific force, body axes
    rate_hz: float
    gyro_rps: np.ndarray | None = None  # (N,3)
    saturated: np.ndarray | None = None  # (N,3) bool
    acc_range_mps2: float | None = None
    source: str = "burst"  # "burst" (format-2 event burst) or "csv" (samples from any logger)
    trigger: str = ""  # why the board stored it ("shock", "free_fall"), "" for CSV
    segment: int | None = None
    part: str = ""  # the accelerometer of a burst ("adis16209", "adxl375"), "" for CSV

    def __post_init__(self):
        self.t_s = np.asarray(self.t_s, float)
        self.acc_mps2 = np.asarray(self.acc_mps2, float)
        if self.saturated is None:
            self.saturated = np.zeros(self.acc_mps2.shape, bool)
        if self.acc_mps2.shape != (self.t_s.size, 3):
            raise ValueError(f"acc_mps2 must have shape ({self.t_s.size}, 3), got {self.acc_mps2.shape}")

    def __len__(self) -> int:
        return int(self.t_s.size)

    @property
    def span_s(self) -> tuple[float, float]:
        return (float(self.t_s[0]), float(self.t_s[-1])) if self.t_s.size else (np.nan, np.nan)


@dataclass
class TripSegment:
    """One recording segment: fused columns, raw flags and where it sits on the board's clock."""

    index: int  # the segment index from its header (or its position)
    columns: dict[str, np.ndarray]  # fusion/columns.py names; t_s since the segment start
    rate_hz: float
    trigger: str = "motion"  # ingest.records.Trigger name, lower case
    start_tick: int | None = None  # board-wide tick of the first record (None: unknown, e.g. CSV)
    flags: np.ndarray | None = None  # ingest.records.RecordFlag bits per record
    bursts: list[AccelWindow] = field(default_factory=list)
    closed: bool = True  # the board closed the segment (False: power loss or a lost last page)
    head_lost: bool = False
    board_serial: int | None = None
    # the GPS fixes that tie the tick to UTC: the tick each was decoded at and its UTC (ms); None
    # where only the fused utc_ms column is known (a live recording's store, a CSV)
    gps_tick: np.ndarray | None = None
    gps_utc_ms: np.ndarray | None = None

    def __post_init__(self):
        t = np.asarray(self.columns["t_s"], float)
        if t.ndim != 1:
            raise ValueError("t_s must be one-dimensional")
        if t.size > 1 and not np.all(np.diff(t) > 0):
            raise ValueError(f"segment {self.index}: t_s must be strictly increasing")
        n = t.size
        for name, v in self.columns.items():
            if np.shape(v) != (n,):
                raise ValueError(f"segment {self.index}: column {name} has shape {np.shape(v)}, expected ({n},)")
        if self.flags is not None and np.shape(self.flags) != (n,):
            raise ValueError(f"segment {self.index}: flags must have one value per record")

    def __len__(self) -> int:
        return int(np.asarray(self.columns["t_s"]).size)

    def col(self, name: str) -> np.ndarray:
        """A column as float64, NaN when fusion did not produce it."""
        v = self.columns.get(name)
        if v is None:
            return np.full(len(self), np.nan)
        return np.asarray(v, float)

    def vector(self, prefix: str, unit: str) -> np.ndarray:
        return np.stack([self.col(f"{prefix}_{axis}_{unit}") for axis in "xyz"], axis=1)
