"""The trip of a dump (or of a live recording) and its events: detected once after fusion,
stored, and read back for the trip page, the event table and the fleet's counts.

The worker's job path (usecases/fusion.py) runs `detect_trip` over the segments it has just
fused and writes the result with `store_dump_trip` in the same unit of work as the
recordings. Reading never detects again: the stored report is evaluated against the board's
event profile (or one named in the request), which is a few microseconds per event
(transport.profiles.evaluate). A dump's own profile overrides its board's (dump_profile);
changing either re-evaluates the stored trips it applies to.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from backend.errors import Conflict, Invalid, NotFound
from backend.permissions import Actor, Resource
from backend.store import EventRow, TripWrite
from backend.usecases.context import App

DEFAULT_PROFILE = "standard"  # transport.profiles: packaged electronics and general goods
MATCH_TOLERANCE_S = 2.0  # a re-detected event within this of an old one of its kind is that event
TRACK_POINTS_MAX = 2000  # the trip's map track, over all segments
EVENT_KINDS = ("shock", "drop", "tilt")
log = logging.getLogger("mrec.trips")


def board_profile(board: dict) -> str:
    """The board's event profile: the one set on it, else the default."""
    return board.get("transport_profile") or DEFAULT_PROFILE


def dump_profile(dump: dict) -> tuple[str, str]:
    """(the profile a dump's trip is judged by, where it comes from: "dump", "board" or
    "default"): the dump's own over its board's over the default (a dump row carries its
    board's as `board_transport_profile`)."""
    if dump.get("transport_profile"):
        return dump["transport_profile"], "dump"
    if dump.get("board_transport_profile"):
        return dump["board_transport_profile"], "board"
    return DEFAULT_PROFILE, "default"


@dataclass
class SegmentInput:
    """What the trip needs to know of one fused segment besides its columns."""

    index: int
    n_samples: int
    t0_s: float  # the segment's first fused t_s (recording time of its first sample)
    recording_id: int | None = None


@dataclass
class Detected:
    """A detection's outcome before it is stored: the report, or why there is none."""

    report: object | None  # transport.TripReport
    inputs: list[SegmentInput]
    track: dict = field(default_factory=dict)
    error: str | None = None
    detect_ms: float = 0.0
    stop_fixes: list[dict] = field(default_factory=list)  # per stop of the report


def _finite(v) -> float | None:
    return None if v is None or not math.isfinite(float(v)) else float(v)


EARTH_RADIUS_M = 6_371_008.8  # IUGG mean radius


def _stop_fixes(trip, report) -> list[dict]:
    """Per stop, the GPS fixes recorded inside it: their mean position and spread (RMS distance
    from the mean, m; local equirectangular). A stop spent idle has none (n_fixes 0)."""
    from transport.places import Positions

    pos = Positions(trip)
    out = []
    for stop in report.stops:
        i0, i1 = np.searchsorted(pos.t_s, [stop.start_s, stop.end_s])
        lat, lon = pos.lat[i0:i1], pos.lon[i0:i1]
        if lat.size == 0:
            out.append({"n_fixes": 0, "mean_lat_deg": None, "mean_lon_deg": None, "spread_m": None})
            continue
        mlat, mlon = float(np.mean(lat)), float(np.mean(lon))
        north = np.deg2rad(lat - mlat) * EARTH_RADIUS_M
        east = np.deg2rad(lon - mlon) * EARTH_RADIUS_M * np.cos(np.deg2rad(mlat))
        spread = float(np.sqrt(np.mean(north**2 + east**2)))
        out.append(
            {
                "n_fixes": int(lat.size),
                "mean_lat_deg": round(mlat, 7),
                "mean_lon_deg": round(mlon, 7),
                "spread_m": round(spread, 2),
            }
        )
    return out


def _track(trip, report) -> dict:
    """Every segment's positions on the trip clock, downsampled to TRACK_POINTS_MAX, with the
    leg each point belongs to (the index into the report's legs)."""
    parts = []
    for p in trip.segments:
        lat, lon = p.segment.col("lat_deg"), p.segment.col("lon_deg")
        ok = np.isfinite(lat) & np.isfinite(lon)
        if ok.any():
            alt = p.segment.col("alt_m")
            parts.append((p.segment.index, p.t_s[ok], lat[ok], lon[ok], alt[ok]))
    total = sum(len(t) for _, t, *_ in parts)
    stride = max(1, math.ceil(total / TRACK_POINTS_MAX))
    out = {"t_s": [], "lat_deg": [], "lon_deg": [], "alt_m": [], "segment_index": [], "leg": []}
    starts = np.array([leg.start_s for leg in report.legs]) if report.legs else np.zeros(0)
    for index, t, lat, lon, alt in parts:
        keep = np.unique(np.r_[np.arange(0, len(t), stride), len(t) - 1])
        leg = np.searchsorted(starts, t[keep], side="right") - 1 if starts.size else np.full(keep.size, -1)
        out["t_s"] += np.round(t[keep], 3).tolist()
        out["lat_deg"] += np.round(lat[keep], 7).tolist()
        out["lon_deg"] += np.round(lon[keep], 7).tolist()
        out["alt_m"] += [_finite(round(float(a), 2)) for a in alt[keep]]
        out["segment_index"] += [int(index)] * keep.size
        out["leg"] += [int(max(x, 0)) if starts.size else None for x in leg]
    return out


def detect_trip(segments, inputs: list[SegmentInput], place_names: bool = True) -> Detected:
    """transport.detect over a dump's fused segments (`segments`: transport.TripSegment, in the
    order of `inputs`). A detection that fails leaves its error, never the fusion's results."""
    from transport import DetectionConfig, detect
    from transport.trip import build_trip

    t0 = time.perf_counter()
    if not segments:
        return Detected(None, inputs, error="the dump has no sensor records: there is no trip")
    try:
        report = detect(segments, DetectionConfig(place_names=place_names))
        trip = build_trip(segments)
        track, fixes = _track(trip, report), _stop_fixes(trip, report)
    except Exception as exc:  # a detector's failure must not cost the dump its fused results
        log.exception("event detection failed")
        return Detected(None, inputs, error=f"event detection failed: {type(exc).__name__}: {exc}")
    return Detected(report, inputs, track, None, 1000.0 * (time.perf_counter() - t0), fixes)


def _segment_rows(report, inputs: list[SegmentInput]) -> list[dict]:
    """The report's segments in trip order, each with its recording and its UTC span."""
    pool: dict[tuple[int, int], list[SegmentInput]] = {}
    for s in inputs:
        pool.setdefault((s.index, s.n_samples), []).append(s)
    start_utc = report.start_utc_ms
    rows = []
    for seg in report.segments:
        matched = pool.get((seg["index"], seg["records"]), [])
        src = matched.pop(0) if matched else None
        utc = lambda t: None if start_utc is None else int(round(start_utc + 1000.0 * t))  # noqa: E731
        rows.append(
            {
                "segment_index": seg["index"],
                "recording_id": src.recording_id if src else None,
                "t0_recording_s": src.t0_s if src else 0.0,
                "start_s": seg["start_s"],
                "end_s": seg["end_s"],
                "start_utc_ms": utc(seg["start_s"]),
                "end_utc_ms": utc(seg["end_s"]),
                "trigger": seg["trigger"],
                "rate_hz": seg["rate_hz"],
                "records": seg["records"],
                "bursts": seg.get("bursts", 0),
                "boot": seg.get("boot", 0),
            }
        )
    return rows


def _segment_of(event, rows: list[dict]) -> dict | None:
    """The segment an event happened in: by its index where one segment has it, else by time."""
    same = [r for r in rows if r["segment_index"] == event.segment]
    if len(same) == 1:
        return same[0]
    inside = [r for r in rows if r["start_s"] - 1e-6 <= event.t_s <= r["end_s"] + 1e-6]
    if inside:
        return inside[0]
    before = [r for r in rows if r["start_s"] <= event.t_s]
    return before[-1] if before else (rows[0] if rows else None)


def _grades(evaluation) -> dict[tuple[str, int], object]:
    return {(a.kind, a.index): a for a in evaluation.assessments if a.kind in EVENT_KINDS}


def _event_rows(report, evaluation, rows: list[dict]) -> list[EventRow]:
    grades = _grades(evaluation)
    out = []
    for kind, items in (("shock", report.shocks), ("drop", report.drops), ("tilt", report.tilts)):
        for i, e in enumerate(items):
            seg = _segment_of(e, rows)
            a = grades[(kind, i)]
            out.append(
                EventRow(
                    kind=kind,
                    kind_index=i,
                    t_s=float(e.t_s),
                    utc_ms=None if _finite(e.utc_ms) is None else int(round(e.utc_ms)),
                    recording_id=seg["recording_id"] if seg else None,
                    t_recording_s=None if seg is None else float(e.t_s - seg["start_s"] + seg["t0_recording_s"]),
                    quality=e.quality,
                    severity=a.severity,
                    verdict=a.verdict,
                    detail=e.as_dict(),
                )
            )
    return sorted(out, key=lambda r: r.t_s)


def _write(detected: Detected, board_id: int, profile: str, calibration_id: int | None) -> TripWrite:
    from transport import evaluate

    if detected.report is None:
        return TripWrite(board_id, profile, None, [], {}, None, {}, [], detected.error, calibration_id)
    report = detected.report
    evaluation = evaluate(report, profile)
    rows = _segment_rows(report, detected.inputs)
    stored = report.as_dict()
    for stop, fixes in zip(stored["stops"], detected.stop_fixes):
        stop["fixes"] = fixes  # the service's addition; TripReport.from_dict passes over it
    return TripWrite(
        board_id=board_id,
        profile=profile,
        report=stored,
        segments=rows,
        track=detected.track,
        verdict=evaluation.verdict,
        counts=evaluation.counts,
        events=_event_rows(report, evaluation, rows),
        calibration_id=calibration_id,
        detect_ms=detected.detect_ms,
    )


def store_dump_trip(app: App, actor: Actor, dump: dict, detected: Detected, calibration_id: int | None = None) -> int:
    """Write a dump's detected trip (the worker, in its results' unit of work); the trip's id.
    `detected.inputs` carry the recording ids the results were stored under."""
    app.permissions.require(actor, "job.process", Resource("dump", dump["id"]))
    profile, _ = dump_profile(app.store.dumps.get(dump["id"]))
    write = _write(detected, dump["board_id"], profile, calibration_id)
    return app.store.trips.put(write, dump_id=dump["id"], tolerance_s=MATCH_TOLERANCE_S)


def detect_live_trip(app: App, actor: Actor, recording_id: int) -> int | None:
    """Detect and store the events of a finished live recording (its own one-segment trip);
    the trip's id, or None when the recording holds too little to detect anything."""
    from fusion.columns import FUSED_COLUMNS
    from transport import TripSegment

    app.permissions.require(actor, "recording.record", Resource("recording", recording_id))
    rec = app.store.recordings.get(recording_id)
    columns = app.store.recordings.read_series(
        recording_id, [*(c for c in FUSED_COLUMNS if c != "t_s"), "record_flags"]
    )
    t = columns["t_s"]
    if t.size < 2:
        return None
    # a live wire may repeat or reorder a time stamp; detection wants strictly increasing times
    keep = np.r_[True, t[1:] > np.maximum.accumulate(t)[:-1]]
    columns = {k: np.asarray(v, float)[keep] for k, v in columns.items()}
    flags = columns.pop("record_flags")  # the records' firmware flags, as a dump's (NaN: stored before they were)
    segment = TripSegment(
        index=int(rec["segment_index"]),
        columns=columns,
        rate_hz=float(rec["rate_hz"]),
        trigger=str(rec["trigger"]).lower(),
        start_tick=rec["start_tick"],
        flags=np.where(np.isfinite(flags), flags, 0).astype(np.uint16),
        board_serial=int(rec["board_serial"]),
    )
    inputs = [SegmentInput(int(rec["segment_index"]), int(t[keep].size), float(t[0]), recording_id)]
    detected = detect_trip([segment], inputs)
    board = app.store.boards.get(int(rec["board_serial"]))
    write = _write(detected, rec["board_id"], board_profile(board), rec["calibration_id"])
    return app.store.trips.put(write, recording_id=recording_id, tolerance_s=MATCH_TOLERANCE_S)


# --- reading ---------------------------------------------------------------------------


@dataclass
class TripView:
    """A stored trip evaluated for a profile: what the trip page shows."""

    dump: dict | None  # the dump whose trip it is; None for a live recording's
    trip: dict
    report: object  # transport.TripReport
    evaluation: object  # transport.Evaluation
    events: list[dict]  # the stored rows, each with its assessment for this profile ("assessment")
    fleet_id: int  # its dump's fleet, or its live recording's board's: the page decides by the role there
    board_serial: int | None = None
    live_recording_id: int | None = None  # the live recording whose trip it is
    profile_source: str = "board"  # where the profile judged by comes from: request, dump, board, default
    dump_profile: str | None = None  # the dump's own profile, if one is set
    board_profile: str = DEFAULT_PROFILE  # its board's (the default where none is set)


def _profile(name):
    """A profile by name (or a transport.Profile as it is); None: the board's."""
    from transport import Profile, ProfileError, get_profile

    if name is None or isinstance(name, Profile):
        return name
    try:
        return get_profile(name)
    except ProfileError as exc:
        raise Invalid(str(exc), code="unknown_profile") from None


def _stored_trip(app: App, dump: dict) -> dict:
    trip = app.store.trips.for_dump(dump["id"])
    if trip is None:
        if dump["status"] in ("queued", "processing"):
            raise Conflict(f"dump {dump['id']} is still being fused; its trip follows", code="trip_not_ready")
        if dump["status"] == "failed":
            raise Conflict(f"dump {dump['id']} failed to fuse: it has no trip", code="dump_failed")
        raise NotFound(f"dump {dump['id']} has no trip yet: reprocess it to detect its events", code="no_trip")
    if trip["report"] is None:
        raise Invalid(f"dump {dump['id']}: {trip['error']}", code="no_trip_report")
    return trip


def _evaluated(app: App, trip: dict, profile) -> tuple:
    """(report, evaluation, events with their assessments) of a stored trip for a profile."""
    from transport import TripReport, evaluate

    report = TripReport.from_dict(trip["report"])
    evaluation = evaluate(report, profile or trip["profile"])
    grades = _grades(evaluation)
    events = app.store.trips.events(trip_id=trip["id"])
    for e in events:
        a = grades.get((e["kind"], e["kind_index"]))
        if a is not None:
            e["severity"], e["verdict"] = a.severity, a.verdict
        e["assessment"] = None if a is None else a.as_dict()
    return report, evaluation, events


def dump_trip(app: App, actor: Actor, dump_id: int, profile=None) -> TripView:
    """The dump's stored trip, its events evaluated for `profile` (a name or a
    transport.Profile; default: the board's)."""
    app.permissions.require(actor, "dump.read", Resource("dump", dump_id))
    chosen = _profile(profile)
    dump = app.store.dumps.get(dump_id)
    trip = _stored_trip(app, dump)
    report, evaluation, events = _evaluated(app, trip, chosen)
    return TripView(
        dump,
        trip,
        report,
        evaluation,
        events,
        fleet_id=dump["fleet_id"],
        board_serial=dump["board_serial"],
        profile_source="request" if chosen is not None else dump_profile(dump)[1],
        dump_profile=dump.get("transport_profile"),
        board_profile=dump.get("board_transport_profile") or DEFAULT_PROFILE,
    )


def recording_trip(app: App, actor: Actor, recording_id: int, profile=None) -> TripView:
    """The trip a recording is part of: its dump's, or a finished live session's own."""
    app.permissions.require(actor, "recording.read", Resource("recording", recording_id))
    chosen = _profile(profile)
    rec = app.store.recordings.get(recording_id)
    if rec["dump_id"] is not None:
        return dump_trip(app, actor, rec["dump_id"], chosen)
    trip = app.store.trips.for_recording(recording_id)
    if trip is None:
        if rec["status"] == "recording":
            raise Conflict(
                f"recording {recording_id} is still live; its trip follows when it ends", code="trip_not_ready"
            )
        raise NotFound(f"recording {recording_id} has no trip: it held too little to detect anything", code="no_trip")
    if trip["report"] is None:
        raise Invalid(f"recording {recording_id}: {trip['error']}", code="no_trip_report")
    report, evaluation, events = _evaluated(app, trip, chosen)
    board = app.store.boards.get(int(rec["board_serial"]))
    return TripView(
        None,
        trip,
        report,
        evaluation,
        events,
        fleet_id=board["fleet_id"],
        board_serial=rec["board_serial"],
        live_recording_id=recording_id,
        profile_source="request" if chosen is not None else "board" if board.get("transport_profile") else "default",
        board_profile=board_profile(board),
    )


def recording_stops(app: App, actor: Actor, recording_id: int) -> list[dict]:
    """The stops of the recording's trip that fall in it, on the recording's own clock: each
    with `from_s`, `to_s` (its t_s), the GPS fixes' `n_fixes`, `mean_lat_deg`, `mean_lon_deg` and
    `spread_m` (as stored beside the report, _stop_fixes). Only stops with fixes; [] where the
    recording has no trip (live, not fused yet)."""
    app.permissions.require(actor, "recording.read", Resource("recording", recording_id))
    rec = app.store.recordings.get(recording_id)
    if rec["dump_id"] is not None:
        trip = app.store.trips.for_dump(rec["dump_id"])
    else:
        trip = app.store.trips.for_recording(recording_id)
    if trip is None or trip["report"] is None:
        return []
    seg = next((s for s in trip["segments"] if s["recording_id"] == recording_id), None)
    if seg is None:
        return []
    shift = seg["t0_recording_s"] - seg["start_s"]  # trip seconds to the recording's t_s
    out = []
    for stop in trip["report"]["stops"]:
        fixes = stop.get("fixes") or {}
        start, end = max(stop["start_s"], seg["start_s"]), min(stop["end_s"], seg["end_s"])
        if fixes.get("n_fixes") and end >= start:
            out.append({"from_s": start + shift, "to_s": end + shift, **fixes})
    return out


@dataclass(frozen=True)
class EventFilter:
    """Which events a list keeps: of these kinds, of these severities, reviewed or not (None: all)."""

    kinds: list[str] | None = None
    severities: list[str] | None = None
    reviewed: bool | None = None

    def keeps(self, e: dict) -> bool:
        return (
            (not self.kinds or e["kind"] in self.kinds)
            and (not self.severities or e["severity"] in self.severities)
            and (self.reviewed is None or e["reviewed"] == self.reviewed)
        )


def dump_events(app: App, actor: Actor, dump_id: int, only: EventFilter = EventFilter()) -> tuple[dict, list[dict]]:
    """(the dump, its events kept by `only`), graded for the board's profile."""
    view = dump_trip(app, actor, dump_id)
    return view.dump, [e for e in view.events if only.keeps(e)]


def recording_events(app: App, actor: Actor, recording_id: int, only: EventFilter = EventFilter()) -> list[dict]:
    """The events that happened during a recording (a dump's segment, or a live session), in
    time order, graded for the board's profile (as stored)."""
    app.permissions.require(actor, "recording.read", Resource("recording", recording_id))
    app.store.recordings.get(recording_id)
    return app.store.trips.events(
        recording_id=recording_id, kinds=only.kinds, severities=only.severities, reviewed=only.reviewed
    )


def get_event(app: App, actor: Actor, event_id: int) -> dict:
    app.permissions.require(actor, "dump.read", Resource("event", event_id))
    return app.store.trips.get_event(event_id)


def review_event(app: App, actor: Actor, event_id: int, *, reviewed: bool, note: str) -> dict:
    """Mark an event reviewed (or not) with a note; who and when are stored with it."""
    from backend.usecases.accounts import record

    app.permissions.require(actor, "event.review", Resource("event", event_id))
    with app.store.transaction():
        row = app.store.trips.review(event_id, bool(reviewed), note, actor.id)
        record(
            app,
            actor,
            "event.review",
            fleet_id=app.store.accounts.fleet_of("event", event_id),
            target=f"event {event_id}",
            reviewed=bool(reviewed),
            note=note,
        )
    return row


def _regrade(app: App, trip: dict, profile: str) -> None:
    """Store a trip's verdict, counts and event grades for `profile` (no detection)."""
    from transport import TripReport, evaluate

    evaluation = evaluate(TripReport.from_dict(trip["report"]), profile)
    grades = {k: (a.severity, a.verdict) for k, a in _grades(evaluation).items()}
    app.store.trips.set_evaluation(trip["id"], profile, evaluation.verdict, evaluation.counts, grades)


def reevaluate_board(app: App, actor: Actor, serial: int) -> int:
    """Grade every stored trip of the board for its current profile (no detection); how many.
    A dump with its own profile keeps it (dump_profile)."""
    app.permissions.require(actor, "board.edit", Resource("board", serial))
    board = app.store.boards.summaries(serial)
    if not board:
        raise NotFound(f"no board with serial {serial}")
    n = 0
    with app.store.transaction():
        for trip in app.store.trips.of_board(board[0]["id"]):
            if trip["report"] is None:
                continue
            if trip["dump_id"] is not None:
                profile, _ = dump_profile(app.store.dumps.get(trip["dump_id"]))
            else:
                profile = board_profile(board[0])
            _regrade(app, trip, profile)
            n += 1
    return n


def set_dump_profile(app: App, actor: Actor, dump_id: int, profile: str | None) -> dict:
    """Give a dump its own event profile over its board's (None: the board's again); its stored
    trip is graded again for the profile that now applies, nothing detected again (an admin of
    its fleet; audit-logged). The dump row."""
    from backend.usecases.accounts import record

    app.permissions.require(actor, "dump.edit", Resource("dump", dump_id))
    if profile is not None:
        _profile(profile)  # an unknown name is Invalid (unknown_profile)
    with app.store.transaction():
        before = app.store.dumps.get(dump_id)
        app.store.dumps.set_profile(dump_id, profile)
        after = app.store.dumps.get(dump_id)
        applied, source = dump_profile(after)
        trip = app.store.trips.for_dump(dump_id)
        if trip is not None and trip["report"] is not None:
            _regrade(app, trip, applied)
        change = {
            "transport_profile_before": before["transport_profile"],
            "transport_profile": profile,
            "applies": f"{applied} (from the {source})",
        }
        fleet_id = app.store.accounts.fleet_of("dump", dump_id)
        record(app, actor, "dump.edit", fleet_id=fleet_id, target=f"dump {dump_id}", **change)
    return app.store.dumps.get(dump_id)


def list_profiles(app: App, actor: Actor) -> list:
    """The named event profiles (transport.profiles), the default first."""
    from transport import PROFILES

    app.permissions.require(actor, "board.read", Resource("profile"))
    return sorted(PROFILES.values(), key=lambda p: p.name != DEFAULT_PROFILE)
