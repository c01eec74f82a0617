"""One call from a recording's segments to everything that happened on the trip.

`detect(segments)` places the segments on one clock (transport.trip), finds the motion states
and legs, the stops and their places, shocks and drops (from high-rate windows where there
are any, else indicative from the 5 Hz records), tilts, data issues and the environment trace,
and returns a `TripReport`. It is run once per recording; transport.profiles.evaluate()
classifies the report for any profile afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from transport.environment import environment_trace
from transport.indicative import IndicativeConfig, detect_in_records
from transport.model import G0_MPS2, AccelWindow, TripSegment
from transport.motion import MotionConfig, motion
from transport.orientation import roll_pitch_deg, up_between
from transport.places import Positions, nearest_place
from transport.quality import QualityConfig, detect_issues
from transport.results import DataIssue, Drop, MotionPeriod, Shock, Stop, TripReport
from transport.shocks import (
    Context,
    ShockConfig,
    analyse_window,
    join_split_pulses,
    without_bounds_measured_elsewhere,
)
from transport.tilts import TiltConfig, detect_tilts
from transport.trip import PlacedSegment, Trip, build_trip

HIGH_RATE_HZ = 50.0  # a segment recorded at least this fast is its own high-rate window
COVER_MARGIN_S = 0.3  # record-level events this close to a high-rate window are the window's
RECORDS_PART = "adis16209"  # the part the records come from, calibrated with the board and fused
# the head of a burst read as the part at rest: the first half of the ADXL375 burst's 20 ms before
# its trigger (docs/hardware.md); the trigger (the ADIS16209's |a| over 1.6 g, 50 Hz bandwidth)
# comes a few ms after a pulse's onset, so the first 10 ms are before it
OFFSET_HEAD_S = 0.01
OFFSET_MIN_WINDOWS = 3  # fewer quiet heads than this: no offset is estimated (a median of 3 is robust to 1)


@dataclass(frozen=True)
class DetectionConfig:
    motion: MotionConfig = field(default_factory=MotionConfig)
    tilt: TiltConfig = field(default_factory=TiltConfig)
    shock: ShockConfig = field(default_factory=ShockConfig)
    indicative: IndicativeConfig = field(default_factory=IndicativeConfig)
    quality: QualityConfig = field(default_factory=QualityConfig)
    place_names: bool = True  # look up the nearest place (the gazetteer loads once per process)

    def as_dict(self) -> dict:
        return {
            "motion": self.motion.as_dict(),
            "tilt": self.tilt.as_dict(),
            "shock": self.shock.as_dict(),
            "indicative": self.indicative.as_dict(),
            "quality": self.quality.as_dict(),
            "place_names": self.place_names,
        }


def _g_local(p: PlacedSegment) -> float:
    """|a| at rest as this board reads it (an uncalibrated board reads 1 % off): the median of
    quiet records, else standard gravity."""
    seg = p.segment
    an = np.linalg.norm(seg.vector("acc", "mps2"), axis=1)
    gyro = np.linalg.norm(seg.vector("gyro", "dps"), axis=1)
    quiet = np.isfinite(an) & (np.abs(an - G0_MPS2) < 0.05 * G0_MPS2) & (np.nan_to_num(gyro, nan=0.0) < 2.0)
    return float(np.median(an[quiet])) if quiet.sum() >= 5 else G0_MPS2


def _context(trip: Trip, p: PlacedSegment, place, g_local: float) -> Context:
    t = p.t_s
    roll, pitch = p.segment.col("roll_deg"), p.segment.col("pitch_deg")
    ok = np.isfinite(roll) & np.isfinite(pitch)
    tr, rr, pr = t[ok], roll[ok], pitch[ok]

    def gravity_body(ts: np.ndarray) -> np.ndarray:
        if tr.size == 0:
            return np.tile([0.0, 0.0, g_local], (np.size(ts), 1))
        return g_local * up_between(ts, tr, rr, pr)

    def attitude_at(ts: float) -> tuple[float, float] | None:
        if tr.size == 0:
            return None
        return roll_pitch_deg(up_between(ts, tr, rr, pr)[0])

    def utc_ms(ts: float) -> float | None:
        u = trip.utc_ms([ts])[0]
        return None if not np.isfinite(u) else float(u)

    return Context(gravity_body, attitude_at, utc_ms, place, g_local)


def _on_trip_clock(w: AccelWindow, p: PlacedSegment) -> AccelWindow:
    return replace(w, t_s=np.asarray(w.t_s, float) + p.start_s, segment=p.segment.index)


def _covered(t: float, spans: list[tuple[float, float]]) -> bool:
    return any(a - COVER_MARGIN_S <= t <= b + COVER_MARGIN_S for a, b in spans)


def part_offsets_mps2(placed: list[tuple[Context, list[AccelWindow]]], quiet_s: float) -> dict[str, np.ndarray]:
    """The 0 g offset of each burst part other than the records' (per axis, m/s^2), from bursts at rest.

    The high-g variant's ADXL375 has no calibration in mrec (docs/hardware.md: an offset of 0.1 g
    per axis and more); the records' ADIS16209 is calibrated and fused, so gravity along the fused
    attitude is what the ADXL375 should read at rest. A burst that opens `quiet_s` or more after any
    other burst (no pulse runs into it) begins at rest: its first OFFSET_HEAD_S minus gravity is the
    part's offset plus noise. The median over such bursts (OFFSET_MIN_WINDOWS or more) is robust to
    a few that begin inside a slow pulse. Without it a 1.56 g bump reads under the 1.5 g of a shock
    on its start and is found only on its end lobe, a bump's length late."""
    timed = sorted(((w.span_s[0], w.span_s[1], ctx, w) for ctx, ws in placed for w in ws if len(w)), key=lambda x: x[0])
    heads: dict[str, list[np.ndarray]] = {}
    last_end = -np.inf
    for t0, t1, ctx, w in timed:
        if w.part and w.part != RECORDS_PART and t0 - last_end >= quiet_s and not w.saturated.any():
            n = max(1, int(round(OFFSET_HEAD_S * w.rate_hz)))
            head = w.acc_mps2[:n] - ctx.gravity_body(w.t_s[:n])
            heads.setdefault(w.part, []).append(head.mean(axis=0))
        last_end = max(last_end, t1)
    return {part: np.median(h, axis=0) for part, h in heads.items() if len(h) >= OFFSET_MIN_WINDOWS}


def _without_offset(w: AccelWindow, offsets: dict[str, np.ndarray]) -> AccelWindow:
    off = offsets.get(w.part)
    return w if off is None else replace(w, acc_mps2=np.where(w.saturated, w.acc_mps2, w.acc_mps2 - off))


def _shocks_and_drops(trip: Trip, cfg: DetectionConfig, place) -> tuple[list[Shock], list[Drop], list[DataIssue]]:
    shocks: list[Shock] = []
    drops: list[Drop] = []
    issues: list[DataIssue] = []
    placed = []
    for p in trip.segments:
        ctx = _context(trip, p, place, _g_local(p))
        placed.append((ctx, [_on_trip_clock(w, p) for w in p.segment.bursts]))
    offsets = part_offsets_mps2(placed, cfg.shock.max_duration_s)
    for p, (ctx, windows) in zip(trip.segments, placed):
        g = ctx.g_local_mps2
        windows = [_without_offset(w, offsets) for w in windows]
        spans = [w.span_s for w in windows if len(w)]
        in_windows: list[Shock] = []
        in_motion: list[tuple[int | None, float]] = []
        for w in windows:
            found = analyse_window(w, ctx, cfg.shock)
            in_windows += found.shocks
            if found.ends_in_motion:
                in_motion.append((w.segment, w.span_s[1]))
            drops += found.drops
            for t0, t1, n in found.held:
                detail = f"the logger repeated {n} sample(s) inside a pulse: its shock figures are lost"
                issues.append(
                    DataIssue(
                        kind="held_samples",
                        t_s=t0,
                        utc_ms=ctx.utc_ms(t0),
                        segment=p.segment.index,
                        source=w.source,
                        rate_hz=w.rate_hz,
                        quality="measured",
                        label=detail,
                        place=None,
                        end_s=t1,
                        duration_s=t1 - t0,
                        detail=detail,
                    )
                )
        in_windows = without_bounds_measured_elsewhere(in_windows, windows)
        shocks += join_split_pulses(in_windows, cfg.shock.merge_s, in_motion, cfg.shock.max_duration_s)
        if p.segment.rate_hz >= HIGH_RATE_HZ and windows:
            continue  # the segment is its own high-rate window (a logger's CSV)
        s, d = detect_in_records(p, g, ctx, cfg.indicative)
        shocks += [e for e in s if not _covered(e.t_s, spans)]
        drops += [e for e in d if not _covered(e.t_s, spans) and not _covered(e.t_impact_s, spans)]
    shocks.sort(key=lambda e: e.t_s)
    drops.sort(key=lambda e: e.t_s)
    # a shock inside a drop's fall-to-impact span is that drop's impact, already reported with it
    shocks = [
        s for s in shocks if not any(d.t_s - COVER_MARGIN_S <= s.t_s <= d.t_impact_s + COVER_MARGIN_S for d in drops)
    ]
    return shocks, drops, issues


def _stops(legs: list[MotionPeriod], positions: Positions, cfg: DetectionConfig) -> list[Stop]:
    out = []
    for leg in legs:
        if leg.mode != "rest" or leg.duration_s < cfg.motion.stop_min_s:
            continue
        pos = positions.around(leg.start_s, leg.end_s)
        place = nearest_place(*pos, names=cfg.place_names) if pos else None
        out.append(
            Stop(leg.start_s, leg.end_s, leg.duration_s, place, leg.recorded_fraction, leg.start_utc_ms, leg.end_utc_ms)
        )
    return out


def detect(segments: list[TripSegment], config: DetectionConfig = DetectionConfig()) -> TripReport:
    trip = build_trip(segments)
    positions = Positions(trip)

    def place(t0: float, t1: float):
        pos = positions.around(t0, t1, max_s=120.0)
        return nearest_place(*pos, names=config.place_names) if pos else None

    states, legs = motion(trip, config.motion)
    for leg in legs:
        if leg.mode != "rest":
            a, b = positions.at(leg.start_s, 120.0), positions.at(leg.end_s, 120.0)
            leg.start_place = nearest_place(*a, names=config.place_names) if a else None
            leg.end_place = nearest_place(*b, names=config.place_names) if b else None
    stops = _stops(legs, positions, config)
    shocks, drops, held = _shocks_and_drops(trip, config, place)
    tilts = detect_tilts(trip, config.tilt, place)
    issues = sorted(detect_issues(trip, config.quality) + held, key=lambda e: e.t_s)
    rest = [s for s in states if s.mode == "rest" and s.recorded_fraction > 0]
    env = environment_trace(trip)
    if env is not None and rest:
        k = next((i for i, t in enumerate(env.t_s) if t >= rest[0].start_s - 60.0), None)
        env.ground_alt_m = env.pressure_alt_min_m[k] if k is not None else None
    recorded = float(sum(p.end_s - p.t_s[0] + 1.0 / p.segment.rate_hz for p in trip.segments))
    return TripReport(
        start_s=trip.start_s,
        end_s=trip.end_s,
        duration_s=trip.duration_s,
        recorded_s=recorded,
        start_utc_ms=trip.start_utc_ms,
        segments=[
            {
                "index": p.segment.index,
                "start_s": float(p.t_s[0]),
                "end_s": p.end_s,
                "trigger": p.segment.trigger,
                "rate_hz": p.segment.rate_hz,
                "boot": p.boot,
                "records": len(p.segment),
                "bursts": len(p.segment.bursts),
            }
            for p in trip.segments
        ],
        idle=[
            {"start_s": s.start_s, "end_s": s.end_s, "kind": s.kind, "known_length": s.known_length} for s in trip.idle
        ],
        states=states,
        legs=legs,
        stops=stops,
        shocks=shocks,
        drops=drops,
        tilts=tilts,
        issues=issues,
        environment=env,
        config=config.as_dict(),
    )
