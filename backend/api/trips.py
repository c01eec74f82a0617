"""A dump's trip as detected after fusion (docs/events.md): its segments on one clock, legs,
stops, events, idle spans, data issues, the profile's verdict, and the track for a map.
Read from the store, never detected on read."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query
from pydantic import BaseModel, Field

from backend.api.common import ERRORS, App, Caller, EventCounts, ProfileName, SqlInt
from backend.api.events import NOT_READY, EventOut, PlaceOut, event_model
from backend.times import ms_to_iso
from backend.usecases import trips

router = APIRouter(tags=["trips"], responses=ERRORS)


def _ms(v) -> int | None:
    return None if v is None else int(round(v))


class TripSegmentOut(BaseModel):
    segment_index: int
    recording_id: int | None
    trigger: str
    rate_hz: float
    records: int
    bursts: int
    boot: int = Field(description="0 for the first power-on, +1 per board restart")
    start_s: float = Field(description="trip seconds")
    end_s: float
    t0_recording_s: float = Field(
        0.0, description="the recording's t_s at the segment's start: trip time t is t - start_s + this there"
    )
    start_utc_ms: int | None
    end_utc_ms: int | None
    start_utc: str | None
    end_utc: str | None


class LegOut(BaseModel):
    mode: str = Field(description="rest, handled, lifted, road, ship, air")
    start_s: float
    end_s: float
    duration_s: float
    start_utc_ms: int | None
    end_utc_ms: int | None
    distance_m: float | None
    mean_speed_mps: float | None
    max_speed_mps: float | None
    confidence: float | None = Field(description="0..1: how clearly the features said this mode")
    recorded_fraction: float | None = Field(description="share of the leg the board recorded (the rest was idle)")
    start_place: PlaceOut | None
    end_place: PlaceOut | None


class StopOut(BaseModel):
    start_s: float
    end_s: float
    duration_s: float
    start_utc_ms: int | None
    end_utc_ms: int | None
    place: PlaceOut | None = Field(
        description="the median fix inside the stop (or the fixes either side of an idle one), with the nearest place name"
    )
    n_fixes: int = Field(description="GPS fixes recorded inside the stop (0: it was spent idle)")
    mean_lat_deg: float | None = Field(description="the mean of those fixes")
    mean_lon_deg: float | None
    spread_m: float | None = Field(description="RMS distance of the fixes from their mean, m")
    recorded_fraction: float | None


class IdleSpanOut(BaseModel):
    """Time between segments: the box was still (idle) or the board had restarted (off)."""

    start_s: float
    end_s: float
    duration_s: float
    kind: Literal["idle", "off"]
    known_length: bool = Field(description="false: no UTC and no tick ties the segments; the length is unknown")


class DataIssueOut(BaseModel):
    kind: str = Field(description="gps_outage, recording_gap, segment_cut, head_lost, board_restart, ...")
    t_s: float
    end_s: float | None
    duration_s: float | None
    utc_ms: int | None
    segment_index: int | None
    detail: str


class ExcursionOut(BaseModel):
    kind: str = Field(description="pressure_altitude or temperature")
    start_s: float
    end_s: float
    duration_s: float
    extreme: float
    limit: float
    unit: str


class ProfileOut(BaseModel):
    name: str
    description: str
    shock_g: float = Field(description="peak dynamic acceleration |a - g| limit")
    drop_m: float
    tilt_deg: float
    upside_down_allowed: bool
    temp_min_c: float
    temp_max_c: float
    pressure_alt_max_m: float
    sources: dict[str, str]


class TrackOut(BaseModel):
    """The whole trip's positions (all segments, downsampled), column-wise; `leg` indexes `legs`."""

    n: int
    t_s: list[float]
    lat_deg: list[float]
    lon_deg: list[float]
    alt_m: list[float | None]
    segment_index: list[int]
    leg: list[int | None]


class Trip(BaseModel):
    dump_id: int | None = Field(description="the dump whose trip it is; null for a live recording's")
    live_recording_id: int | None = Field(description="the live recording whose trip it is (its one segment)")
    board_serial: int | None
    fleet_id: int = Field(description="the fleet of its dump (or live recording): the caller's role there decides")
    start_utc_ms: int | None
    start_utc: str | None
    duration_s: float = Field(description="first record to last, idle spans included")
    recorded_s: float
    segments: list[TripSegmentOut]
    idle: list[IdleSpanOut]
    legs: list[LegOut]
    stops: list[StopOut]
    events: list[EventOut]
    issues: list[DataIssueOut]
    profile: ProfileOut = Field(description="the profile the events are judged by")
    profile_source: Literal["request", "dump", "board", "default"] = Field(
        description="where that profile comes from: ?profile=, the dump's own, its board's, or the default"
    )
    dump_profile: ProfileName | None = Field(description="the dump's own profile (null: none set, its board's applies)")
    board_profile: ProfileName = Field(description="its board's profile (the default where none is set)")
    calibration_id: int | None = Field(
        description="the calibration its data was fused with when the events were detected (null: "
        "uncalibrated, the datasheet's nominal values)"
    )
    verdict: Literal["pass", "fail", "undetermined"]
    counts: EventCounts
    excursions: list[ExcursionOut]
    track: TrackOut
    detected_at: str
    detect_ms: float | None = Field(description="how long the detection took in the worker")


def _profile(p) -> ProfileOut:
    return ProfileOut(**p.as_dict())


def _period(p) -> dict:
    return dict(
        start_s=p.start_s,
        end_s=p.end_s,
        duration_s=p.duration_s,
        start_utc_ms=_ms(p.start_utc_ms),
        end_utc_ms=_ms(p.end_utc_ms),
        recorded_fraction=p.recorded_fraction,
    )


def _place(p) -> PlaceOut | None:
    return None if p is None else PlaceOut(**p.as_dict())


def _fixes(stored_stops: list[dict], i: int) -> dict:
    """The stop's fixes as the service stored them beside the report (none: a trip stored without)."""
    none = {"n_fixes": 0, "mean_lat_deg": None, "mean_lon_deg": None, "spread_m": None}
    return stored_stops[i].get("fixes") or none if i < len(stored_stops) else none


def _nan(v):
    return None if v is None or v != v else v


def trip_model(view: trips.TripView) -> Trip:
    r, ev, row = view.report, view.evaluation, view.trip
    dump_id = None if view.dump is None else view.dump["id"]
    track = row["track"] or {}
    return Trip(
        dump_id=dump_id,
        live_recording_id=view.live_recording_id,
        board_serial=view.board_serial,
        fleet_id=view.fleet_id,
        start_utc_ms=_ms(r.start_utc_ms),
        start_utc=ms_to_iso(_ms(r.start_utc_ms)),
        duration_s=r.duration_s,
        recorded_s=r.recorded_s,
        segments=[
            TripSegmentOut(**s, start_utc=ms_to_iso(s["start_utc_ms"]), end_utc=ms_to_iso(s["end_utc_ms"]))
            for s in row["segments"]
        ],
        idle=[IdleSpanOut(duration_s=s["end_s"] - s["start_s"], **s) for s in r.idle],
        legs=[
            LegOut(
                mode=leg.mode,
                **_period(leg),
                distance_m=_nan(leg.distance_m),
                mean_speed_mps=_nan(leg.mean_speed_mps),
                max_speed_mps=_nan(leg.max_speed_mps),
                confidence=_nan(leg.confidence),
                start_place=_place(leg.start_place),
                end_place=_place(leg.end_place),
            )
            for leg in r.legs
        ],
        stops=[
            StopOut(**_period(s), place=_place(s.place), **_fixes(row["report"]["stops"], i))
            for i, s in enumerate(r.stops)
        ],
        events=[event_model({**e, "dump_id": dump_id}) for e in view.events],
        issues=[
            DataIssueOut(
                kind=i.kind,
                t_s=i.t_s,
                end_s=_nan(i.end_s),
                duration_s=_nan(i.duration_s),
                utc_ms=_ms(_nan(i.utc_ms)),
                segment_index=i.segment,
                detail=i.detail,
            )
            for i in r.issues
        ],
        profile=_profile(ev.profile),
        profile_source=view.profile_source,
        dump_profile=view.dump_profile,
        board_profile=view.board_profile,
        calibration_id=row.get("calibration_id"),
        verdict=ev.verdict,
        counts=EventCounts(**{k: ev.counts.get(k, 0) for k in ("high", "medium", "low", "excursions")}),
        excursions=[ExcursionOut(**x.as_dict()) for x in ev.excursions],
        track=TrackOut(n=len(track.get("t_s", [])), **{k: track.get(k, []) for k in TrackOut.model_fields if k != "n"}),
        detected_at=row["detected_at"],
        detect_ms=row["detect_ms"],
    )


PROFILE_QUERY = Query(None, description="judge the events by this profile (default: the board's)")


@router.get("/api/dumps/{dump_id}/trip", response_model=Trip, responses=NOT_READY)
def dump_trip(
    dump_id: SqlInt,
    app: App,
    actor: Caller,
    profile: ProfileName | None = PROFILE_QUERY,
) -> Trip:
    """The dump's trip: its segments in time order with the idle spans between them, the legs
    and stops, every event with its figures and review, data issues, the profile's verdict, and
    the whole trip's track for a map (each point with its leg). 409 while the dump is fused."""
    return trip_model(trips.dump_trip(app, actor, dump_id, profile))


@router.get("/api/recordings/{recording_id}/trip", response_model=Trip, responses=NOT_READY)
def recording_trip(
    recording_id: SqlInt,
    app: App,
    actor: Caller,
    profile: ProfileName | None = PROFILE_QUERY,
) -> Trip:
    """The trip the recording is part of: its dump's (the same answer as the dump's trip), or a
    finished live session's own one-segment trip. 409 while the dump is fused or the session is live."""
    return trip_model(trips.recording_trip(app, actor, recording_id, profile))


@router.get("/api/profiles", response_model=list[ProfileOut])
def list_profiles(app: App, actor: Caller) -> list[ProfileOut]:
    """The named event profiles (limits and where they come from), the default first."""
    return [_profile(p) for p in trips.list_profiles(app, actor)]
