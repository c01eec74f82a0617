"""A trip: a dump's segments in time order on one clock, with the idle spans between them.

The board records only while something changes, so a dump is a handful of segments with
hours between them. The trip clock (`t_s`, seconds) starts at the trip's first record. The
time between two segments comes from UTC where both have it (docs/recorder-format.md: readers
take the time between segments from UTC, not from ticks), else from the board-wide tick, which
never resets between segments. Between segments the board was idle and watching: the box was
still, or it would have recorded. After a restart (a POWER_ON segment that is not the first,
or a segment cut by power loss) the span before it is "off": nothing is known about it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ingest import record_counter
from transport.model import TripSegment

CLOCK_TOLERANCE_S = 1.0  # a segment placed this much before the previous end is a clock fault
TICK_CLOCK_TOLERANCE_MS = 500.0  # a fix this far off the tick's line is an outlier (as Segment.tick_to_utc)


@dataclass
class IdleSpan:
    start_s: float
    end_s: float
    kind: str  # "idle" (board watching, box still) or "off" (board restarted; unknown)
    known_length: bool = True  # False: no UTC and no tick tie, the span's length is unknown (0 shown)
    after_segment: int | None = None
    before_segment: int | None = None

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


@dataclass
class PlacedSegment:
    segment: TripSegment
    start_s: float  # trip time of the segment's first record
    boot: int  # 0 for the first power-on, +1 per restart
    t_s: np.ndarray = field(repr=False, default=None)  # trip time of every record

    @property
    def end_s(self) -> float:
        return float(self.t_s[-1]) if self.t_s.size else self.start_s


@dataclass
class Trip:
    segments: list[PlacedSegment]
    idle: list[IdleSpan]
    restarts: list[float]  # trip times at which the board had restarted
    clock_faults: list[int]  # segment indices whose start had to be moved after the previous end
    start_utc_ms: float | None = None  # UTC of trip time 0, where any segment has UTC

    @property
    def start_s(self) -> float:
        return self.segments[0].start_s if self.segments else 0.0

    @property
    def end_s(self) -> float:
        return self.segments[-1].end_s if self.segments else 0.0

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def utc_ms(self, t_s) -> np.ndarray:
        """UTC of trip times (NaN when the trip has no absolute time)."""
        t = np.asarray(t_s, float)
        if self.start_utc_ms is None:
            return np.full(t.shape, np.nan)
        return self.start_utc_ms + t * 1000.0

    def series(self, *names: str) -> dict[str, np.ndarray]:
        """Columns of every segment joined in time order, with `t_s` (trip clock) and `segment`
        (the segment's index). Detectors that need a gap to break a run look at `segment`."""
        out = {
            "t_s": np.concatenate([p.t_s for p in self.segments]) if self.segments else np.zeros(0),
            "segment": np.concatenate([np.full(p.t_s.size, p.segment.index) for p in self.segments])
            if self.segments
            else np.zeros(0, int),
        }
        for name in names:
            out[name] = np.concatenate([p.segment.col(name) for p in self.segments]) if self.segments else np.zeros(0)
        return out

    def segment_at(self, t_s: float) -> PlacedSegment | None:
        for p in self.segments:
            if p.start_s - 1e-9 <= t_s <= p.end_s + 1e-9:
                return p
        return None


def _utc_line(seg: TripSegment) -> tuple[float, float] | None:
    """(utc_ms at segment time 0, utc_ms of the last record) where the segment has absolute time."""
    utc = seg.col("utc_ms")
    ok = np.isfinite(utc) & (utc > 0)
    if not ok.any():
        return None
    t = seg.col("t_s")
    # utc is a line in t: take it at the ends through the known samples (robust to a few holes)
    k = np.flatnonzero(ok)
    offset = float(np.median(utc[k] - t[k] * 1000.0))
    return offset, offset + float(t[-1]) * 1000.0


def _restarted(seg: TripSegment, prev: TripSegment | None) -> bool:
    return prev is not None and (seg.trigger == "power_on" or not prev.closed)


@dataclass(frozen=True)
class TickClock:
    """One boot's tick tied to UTC: utc_ms = utc0_ms + ms_per_tick * (tick - ref_tick), fitted
    through the GPS fixes of all the boot's segments."""

    ref_tick: int
    utc0_ms: float
    ms_per_tick: float

    def utc_ms(self, tick: int) -> float:
        return self.utc0_ms + self.ms_per_tick * float(record_counter.offset(tick, self.ref_tick))


def _tick_clock(group: list[TripSegment]) -> TickClock | None:
    """The boot's tick clock where its segments' fixes lie on one line, else None.

    Each fix is stamped with the tick at which the board decoded it, some 0.1-0.3 s after its UTC
    second (the receiver's latency), rounded down to the tick's period: a segment's own line
    through a few minutes of fixes is off by the median of those draws, 10-50 ms from one segment
    to the next, and a trip placed segment by segment from UTC carries that into every event. The tick
    itself is exact between records; where it ran through the idle spans (the fixes of every
    segment agree with one line within TICK_CLOCK_TOLERANCE_MS) one line through all the boot's
    fixes (thousands) places every segment on the same clock, off by the same latency for all.
    Where the firmware paused it while idle the segments disagree by the idle time: None (each
    segment is placed from its own UTC, docs/recorder-format.md)."""
    segs = [s for s in group if s.start_tick is not None and s.gps_tick is not None and len(s.gps_tick)]
    if len(segs) < 2 or len(segs) != len(group) or len({s.rate_hz for s in segs}) != 1:
        return None
    ref = int(segs[0].start_tick)
    nominal = 1000.0 / segs[0].rate_hz
    x = np.concatenate([record_counter.offset(np.asarray(s.gps_tick, np.int64), ref) for s in segs]).astype(float)
    y = np.concatenate([np.asarray(s.gps_utc_ms, float) for s in segs])
    which = np.concatenate([np.full(len(s.gps_tick), k) for k, s in enumerate(segs)])
    offset = float(np.median(y - x * nominal))
    keep = np.abs(y - (offset + x * nominal)) < TICK_CLOCK_TOLERANCE_MS
    if keep.sum() < 2:
        return None
    slope = nominal
    if np.ptp(x[keep]) * nominal >= 10_000.0:
        b, _ = np.polyfit(x[keep], y[keep], 1)
        if abs(b / nominal - 1.0) < 0.01:
            slope = float(b)
    # the mean, not the median: the residuals are latency rounded down to the tick's period (at
    # 5 Hz mostly 0 or -200 ms), whose median jumps by the period where their mean converges
    offset = float(np.mean(y[keep] - slope * x[keep]))
    residual = y - (offset + slope * x)
    for k in range(len(segs)):
        mine = which == k
        if abs(float(np.median(residual[mine]))) > TICK_CLOCK_TOLERANCE_MS:
            return None  # the tick did not run through this idle span
    return TickClock(ref, offset, slope)


def _tick_clocks(segments: list[TripSegment]) -> dict[int, TickClock]:
    """The tick clock of each boot (by id of its segments), where one fits."""
    groups: list[list[TripSegment]] = []
    prev = None
    for seg in segments:
        if not groups or _restarted(seg, prev):
            groups.append([])
        groups[-1].append(seg)
        prev = seg
    out = {}
    for group in groups:
        clock = _tick_clock(group)
        if clock is not None:
            out.update({id(s): clock for s in group})
    return out


def _first_tick(seg: TripSegment) -> int:
    return record_counter.advance(int(seg.start_tick), round(float(seg.col("t_s")[0]) * seg.rate_hz))


def _last_tick(seg: TripSegment) -> int:
    return record_counter.advance(int(seg.start_tick), round(float(seg.col("t_s")[-1]) * seg.rate_hz))


def build_trip(segments: list[TripSegment]) -> Trip:
    """Place segments (in the order the parser gives: time order) on one trip clock."""
    placed: list[PlacedSegment] = []
    idle: list[IdleSpan] = []
    restarts: list[float] = []
    faults: list[int] = []
    boot = 0
    start_utc: float | None = None
    prev: PlacedSegment | None = None
    prev_utc = None
    segments = [s for s in segments if len(s)]
    clocks = _tick_clocks(segments)
    for seg in segments:
        t_local = seg.col("t_s")
        utc = _utc_line(seg)
        clock = clocks.get(id(seg))
        if clock is not None:  # the boot's tick clock: UTC at t_s = 0 and at the last record
            u0 = clock.utc_ms(_first_tick(seg)) - float(t_local[0]) * 1000.0
            utc = (u0, clock.utc_ms(_last_tick(seg)))
        restarted = _restarted(seg, prev.segment if prev else None)
        if restarted:
            boot += 1
        if prev is None:
            start = -float(t_local[0])  # trip time 0 is the trip's first record
            known = True
        else:
            gap = None
            if clock is not None and clocks.get(id(prev.segment)) is clock:
                gap = (clock.utc_ms(_first_tick(seg)) - clock.utc_ms(_last_tick(prev.segment))) / 1000.0
            elif utc is not None and prev_utc is not None:
                gap = (utc[0] + float(t_local[0]) * 1000.0 - prev_utc[1]) / 1000.0
            elif (
                not restarted
                and seg.start_tick is not None
                and prev.segment.start_tick is not None
                and seg.rate_hz == prev.segment.rate_hz
            ):
                end_tick = prev.segment.start_tick + round(float(prev.segment.col("t_s")[-1]) * prev.segment.rate_hz)
                gap = record_counter.offset(seg.start_tick, end_tick) / seg.rate_hz + float(t_local[0])
            known = gap is not None
            min_gap = 1.0 / seg.rate_hz
            if gap is None:
                gap = min_gap
            elif gap < min_gap - CLOCK_TOLERANCE_S:
                faults.append(seg.index)
                gap = min_gap
            gap = max(gap, min_gap)
            start = prev.end_s + gap - float(t_local[0])  # gap is to the first record
            if gap > min_gap * 1.5 or not known:
                idle.append(
                    IdleSpan(
                        prev.end_s,
                        prev.end_s + gap,
                        "off" if restarted else "idle",
                        known,
                        prev.segment.index,
                        seg.index,
                    )
                )
        if restarted:
            restarts.append(start)
        p = PlacedSegment(seg, start, boot, t_local + start)
        if start_utc is None and utc is not None:
            start_utc = utc[0] - start * 1000.0
        placed.append(p)
        prev, prev_utc = p, utc
    return Trip(placed, idle, restarts, faults, start_utc)
