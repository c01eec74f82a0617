"""A trip's events (shocks, drops, tilts) per dump and per recording, their exports, and the
reviewer's mark and note on one (docs/events.md)."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Query
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field

from backend import event_exports
from backend.api.common import ERRORS, App, Caller, ErrorResponse, FreeText, SqlInt
from backend.times import ms_to_iso
from backend.usecases import trips

router = APIRouter(tags=["events"], responses=ERRORS)

EventKind = Literal["shock", "drop", "tilt"]
Severity = Literal["high", "medium", "low"]
NOT_READY = {409: {"model": ErrorResponse, "description": "the dump is still being fused, or failed: no trip"}}


class PlaceOut(BaseModel):
    lat_deg: float
    lon_deg: float
    name: str | None = Field(None, description="nearest place of 1,000 or more inhabitants (offline gazetteer)")
    admin: str | None = None
    country_code: str | None = None
    distance_km: float | None = None


class OrientationOut(BaseModel):
    roll_deg: float | None
    pitch_deg: float | None
    tilt_deg: float | None = Field(description="angle between the box's top and up")
    side_up: str


class Review(BaseModel):
    reviewed: bool
    note: str
    reviewed_by: str | None = Field(description="the actor's id")
    reviewed_at: str | None


class Assessment(BaseModel):
    """The event judged by the profile: what was compared, against which limit."""

    figure: float | None
    limit: float | None
    unit: str
    verdict: str
    severity: str
    reason: str


class EventOut(BaseModel):
    """One shock, drop or tilt with its figures (units in the names). Figures of another kind
    are null. `indicative`: from the 5 Hz records, an estimate and never a measurement;
    `saturated`: the accelerometer sat at its range, peaks and velocity changes are lower bounds."""

    id: int
    kind: EventKind
    severity: Severity = Field(description="for the profile: high (fails it), medium, low")
    verdict: Literal["pass", "fail", "undetermined"]
    assessment: Assessment | None = None
    dump_id: int | None
    board_serial: int
    t_s: float = Field(description="trip seconds (the trip clock starts at the dump's first record)")
    utc_ms: int | None
    utc: str | None
    recording_id: int | None
    t_recording_s: float | None = Field(description="seconds on the recording's own t_s axis")
    segment_index: int | None
    source: str = Field(description="records (5 Hz), burst or csv")
    rate_hz: float | None
    quality: Literal["measured", "indicative", "saturated"]
    label: str = Field(description="the headline figure as a person should read it")
    indicative: bool
    saturated: bool
    place: PlaceOut | None
    struck_face: str | None = Field(description="the face struck (shock), or the impact face (drop)")
    # shocks
    peak_g: float | None = None
    peak_dynamic_g: float | None = None
    peak_axis_g: list[float | None] | None = None
    duration_ms: float | None = None
    delta_v_mps: float | None = None
    saturated_ms: float | None = None
    t_peak_s: float | None = None
    # drops
    t_impact_s: float | None = None
    fall_time_s: float | None = None
    height_m: float | None = None
    height_from_fall_m: float | None = None
    height_from_dv_m: float | None = None
    impact_delta_v_mps: float | None = None
    impact_peak_g: float | None = None
    before: OrientationOut | None = None
    after: OrientationOut | None = None
    # tilts
    end_s: float | None = None
    duration_s: float | None = None
    max_tilt_deg: float | None = None
    t_max_s: float | None = None
    side_up: str | None = None
    upside_down: bool | None = None
    tip_over: bool | None = None
    at_max: OrientationOut | None = None
    recorded_fraction: float | None = None
    review: Review


_SHARED = {"kind", "t_s", "utc_ms", "segment", "source", "rate_hz", "quality", "label", "place"}


def event_model(row: dict) -> EventOut:
    d = row["detail"]
    figures = {k: v for k, v in d.items() if k in EventOut.model_fields and k not in _SHARED}
    quality = row["quality"]
    return EventOut(
        id=row["id"],
        kind=row["kind"],
        severity=row["severity"],
        verdict=row["verdict"],
        assessment=None if not row.get("assessment") else Assessment(**row["assessment"]),
        dump_id=row.get("dump_id"),
        board_serial=row["board_serial"],
        t_s=round(row["t_s"], 6),
        utc_ms=row["utc_ms"],
        utc=ms_to_iso(row["utc_ms"]),
        recording_id=row["recording_id"],
        t_recording_s=None if row["t_recording_s"] is None else round(row["t_recording_s"], 6),
        segment_index=d.get("segment"),
        source=d.get("source") or "records",
        rate_hz=d.get("rate_hz"),
        quality=quality,
        label=d.get("label") or "",
        indicative=quality == "indicative",
        saturated=quality == "saturated" or bool(d.get("lower_bound")) or bool(d.get("impact_lower_bound")),
        place=None if not d.get("place") else PlaceOut(**d["place"]),
        struck_face=d.get("face") if row["kind"] == "shock" else d.get("impact_face"),
        **figures,
        review=Review(
            reviewed=row["reviewed"],
            note=row["review_note"],
            reviewed_by=row["reviewed_by"],
            reviewed_at=row["reviewed_at"],
        ),
    )


class ReviewIn(BaseModel):
    """A reviewer's mark and note (at most 4000 characters; line breaks allowed)."""

    model_config = ConfigDict(extra="forbid")

    reviewed: bool
    note: FreeText = ""


def event_filter(
    kind: list[EventKind] | None = Query(None, description="only these kinds (repeat the parameter for several)"),
    severity: list[Severity] | None = Query(None, description="only these severities, for the board's profile"),
    reviewed: bool | None = Query(None, description="only reviewed (true) or unreviewed (false) events"),
) -> trips.EventFilter:
    return trips.EventFilter(kinds=kind, severities=severity, reviewed=reviewed)


Filter = Annotated[trips.EventFilter, Depends(event_filter)]


@router.get("/api/dumps/{dump_id}/events", response_model=list[EventOut], responses=NOT_READY)
def dump_events(dump_id: SqlInt, app: App, actor: Caller, only: Filter) -> list[EventOut]:
    """The dump's events in time order, graded for its board's profile."""
    _, rows = trips.dump_events(app, actor, dump_id, only)
    return [event_model(r) for r in rows]


@router.get("/api/recordings/{recording_id}/events", response_model=list[EventOut])
def recording_events(recording_id: SqlInt, app: App, actor: Caller, only: Filter) -> list[EventOut]:
    """The events that happened during the recording (a dump's segment or a live session)."""
    return [event_model(r) for r in trips.recording_events(app, actor, recording_id, only)]


def _attachment(dump_id: int, extension: str) -> dict[str, str]:
    return {"Content-Disposition": f'attachment; filename="dump-{dump_id}-events.{extension}"'}


@router.get(
    "/api/dumps/{dump_id}/events.csv",
    response_class=Response,
    responses={200: {"content": {"text/csv": {}}}, **NOT_READY},
)
def dump_events_csv(dump_id: SqlInt, app: App, actor: Caller):
    """The dump's events as CSV: one row each, units in the column names, UTC as exact integer
    milliseconds, the review and its note included."""
    dump, rows = trips.dump_events(app, actor, dump_id)
    text = event_exports.events_csv([event_model(r).model_dump() for r in rows])
    return Response(text, media_type="text/csv", headers=_attachment(dump["id"], "csv"))


@router.get(
    "/api/dumps/{dump_id}/events.geojson",
    response_class=Response,
    responses={200: {"content": {"application/geo+json": {}}}, **NOT_READY},
)
def dump_events_geojson(dump_id: SqlInt, app: App, actor: Caller):
    """The dump's events as a GeoJSON FeatureCollection of points (null geometry where the
    event has no position), with the CSV's columns as properties."""
    dump, rows = trips.dump_events(app, actor, dump_id)
    text = event_exports.events_geojson([event_model(r).model_dump() for r in rows], dump["id"])
    return Response(text, media_type="application/geo+json", headers=_attachment(dump["id"], "geojson"))


@router.get("/api/events/{event_id}", response_model=EventOut)
def get_event(event_id: SqlInt, app: App, actor: Caller) -> EventOut:
    return event_model(trips.get_event(app, actor, event_id))


@router.put("/api/events/{event_id}/review", response_model=EventOut)
def review_event(event_id: SqlInt, body: ReviewIn, app: App, actor: Caller) -> EventOut:
    """Mark the event reviewed (or not) and set its note; the reviewer and the time are stored.
    The review stays with the event when its dump is reprocessed and the event is found again."""
    return event_model(trips.review_event(app, actor, event_id, reviewed=body.reviewed, note=body.note))
