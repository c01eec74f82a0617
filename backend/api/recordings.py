"""Recordings and their fused series: the query side of the dashboard, plus exports."""

from __future__ import annotations

import json
import re
from datetime import datetime
from typing import Annotated, Literal

import numpy as np
from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse, Response, StreamingResponse
from pydantic import BaseModel, Field, WithJsonSchema

from backend.api.common import ERRORS, ApiError, App, Caller, SqlInt, SqlOffset
from backend.times import ms_to_iso
from backend.usecases import recordings
from fusion.columns import FUSED_COLUMNS

router = APIRouter(prefix="/api/recordings", tags=["recordings"], responses=ERRORS)


class DamageSummary(BaseModel):
    """What the recording's header says: damaged or not, and why, in sentences."""

    damaged: bool
    missing_records: int
    lost: list[str]


class Recording(BaseModel):
    id: int
    board_serial: int
    fleet_id: int = Field(description="its board's fleet: the caller's role there decides what they may do to it")
    board_name: str | None
    measures_airspeed: bool  # the board has a pitot; else airspeed is null in the series and exports
    dump_id: int | None  # None for a live session
    source: str  # dump | live
    segment_index: int
    trigger: str
    start_tick: int | None  # board tick of the first record: record i has tick start_tick + round(t_s * rate_hz)
    status: str  # recording (live, growing) | ready
    start_utc: str | None
    end_utc: str | None
    start_utc_ms: int | None
    end_utc_ms: int | None
    rate_hz: float
    n_samples: int
    duration_s: float
    damage: dict
    damage_summary: DamageSummary
    summary: dict
    calibration_id: int | None
    updated_at: str


class Series(BaseModel):
    recording_id: int
    fields: list[str]
    units: dict[str, str]
    n_total: int  # samples in the requested time window at full resolution
    n: int  # samples returned
    downsampled: bool
    t_s: list[float]
    series: dict[str, list[float | None]]  # null where the value is unknown (NaN)


def _model(row: dict) -> Recording:
    return Recording(
        id=row["id"],
        board_serial=row["board_serial"],
        fleet_id=row["fleet_id"],
        board_name=row["board_name"],
        measures_airspeed=row["measures_airspeed"],
        dump_id=row["dump_id"],
        source=row["source"],
        segment_index=row["segment_index"],
        trigger=row["trigger"],
        start_tick=row["start_tick"],
        status=row["status"],
        start_utc=ms_to_iso(row["start_utc_ms"]),
        end_utc=ms_to_iso(row["end_utc_ms"]),
        start_utc_ms=row["start_utc_ms"],
        end_utc_ms=row["end_utc_ms"],
        rate_hz=row["rate_hz"],
        n_samples=row["n_samples"],
        duration_s=row["duration_s"],
        damage=row["damage"],
        damage_summary=DamageSummary(**recordings.damage_summary(row)),
        summary=row["summary"],
        calibration_id=row["calibration_id"],
        updated_at=row["updated_at"],
    )


_MAX_TIME_MS = 253_402_300_800_000  # 10000-01-01T00:00:00Z
# RFC 3339 (the schema's date-time): what the schema promises is exactly what is parsed.
_RFC3339 = re.compile(r"\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}(\.\d+)?(Z|[+-]\d{2}:\d{2})")
_EPOCH_MS = re.compile(r"-?\d+")

# A time in a query: RFC 3339 or integer epoch milliseconds, as /openapi.json says.
TimeParam = Annotated[
    str,
    WithJsonSchema(
        {
            "anyOf": [
                {"type": "string", "format": "date-time"},
                {"type": "integer", "minimum": -_MAX_TIME_MS, "maximum": _MAX_TIME_MS},
            ]
        }
    ),
]

_FIELD = "|".join(re.escape(c) for c in FUSED_COLUMNS)
# Fused column names separated by commas (no spaces), each one of FUSED_COLUMNS.
FieldList = Annotated[
    str,
    WithJsonSchema(
        {"type": "string", "pattern": rf"^(?:{_FIELD})(?:,(?:{_FIELD}))*$", "examples": ["roll_deg,speed_mps"]}
    ),
]


def _parse_time(value: str | None, name: str) -> int | None:
    """RFC 3339 with a Z or an offset, or milliseconds since the epoch; anything else is a
    400 naming the parameter (the schema's anyOf, applied as written)."""
    if value is None:
        return None
    if _EPOCH_MS.fullmatch(value):
        ms = int(value)
        if abs(ms) > _MAX_TIME_MS:
            raise ApiError(400, "bad_time", f"{name}: {value} ms is not a time between the years 1 and 9999")
        return ms
    try:
        if not _RFC3339.fullmatch(value):
            raise ValueError(value)
        dt = datetime.fromisoformat(value.replace("Z", "+00:00"))
    except ValueError:
        raise ApiError(
            400, "bad_time", f"{name}: not an RFC 3339 time (2026-12-16T14:52:00Z) or epoch milliseconds: {value!r}"
        ) from None
    return int(dt.timestamp() * 1000)


def _fields(fields: str | None) -> list[str] | None:
    """The comma-separated names as given (an empty or unknown one is a 400 from the use case)."""
    return fields.split(",") if fields is not None else None


@router.get("", response_model=list[Recording])
def list_recordings(
    app: App,
    actor: Caller,
    board: SqlInt | None = Query(None, description="board serial"),
    dump: SqlInt | None = Query(None, description="dump id"),
    start: TimeParam | None = Query(
        None, description="only recordings still running at or after this time (RFC 3339 or epoch ms)"
    ),
    end: TimeParam | None = Query(
        None, description="only recordings started at or before this time (RFC 3339 or epoch ms)"
    ),
    limit: int = Query(1000, ge=1, le=10000),
    offset: SqlOffset = 0,
    order: Literal["newest", "oldest"] = Query(
        "newest",
        description="by start time: newest first, or oldest "
        "first (a dump's segments in the order the board recorded them)",
    ),
) -> list[Recording]:
    """Recordings, each with its trigger, start time and source (a live session has no dump)."""
    rows = recordings.list_recordings(
        app,
        actor,
        board_serial=board,
        dump_id=dump,
        start_utc_ms=_parse_time(start, "start"),
        end_utc_ms=_parse_time(end, "end"),
        limit=limit,
        offset=offset,
        oldest_first=order == "oldest",
    )
    return [_model(r) for r in rows]


@router.get("/{recording_id}", response_model=Recording)
def get_recording(recording_id: SqlInt, app: App, actor: Caller) -> Recording:
    return _model(recordings.get_recording(app, actor, recording_id))


def _jsonable(a: np.ndarray, name: str) -> list:
    """A column as JSON numbers: short (rounded to what its stored precision holds), null for NaN."""
    a = np.asarray(a, dtype=np.float64)
    if recordings.COLUMN_DTYPES[name].itemsize == 4:
        a = np.round(a, 6)
    elif name not in ("lat_deg", "lon_deg", "utc_ms"):
        a = np.round(a, 9)
    if np.isfinite(a).all():
        return a.tolist()
    return np.where(np.isfinite(a), a, None).tolist()


@router.get("/{recording_id}/series", response_model=Series)
def get_series(
    recording_id: SqlInt,
    app: App,
    actor: Caller,
    fields: FieldList | None = Query(None, description="comma-separated fused columns (default: all)"),
    points: int | None = Query(
        None, ge=4, le=1_000_000, description="about this many points (MinMax-LTTB); full resolution when omitted"
    ),
    t_min: float | None = Query(None, description="window start, seconds since the recording start"),
    t_max: float | None = Query(None, description="window end, seconds since the recording start"),
):
    data, names, n_total, downsampled = recordings.read_series(
        app, actor, recording_id, _fields(fields), points=points, t_min_s=t_min, t_max_s=t_max
    )
    body = {
        "recording_id": recording_id,
        "fields": names,
        "units": {f: FUSED_COLUMNS[f] for f in ["t_s", *names]},
        "n_total": n_total,
        "n": int(data["t_s"].shape[0]),
        "downsampled": downsampled,
        "t_s": _jsonable(data["t_s"], "t_s"),
        "series": {f: _jsonable(data[f], f) for f in names},
    }
    return JSONResponse(body)


def _attachment(recording_id: int, extension: str) -> dict[str, str]:
    """Every download of a recording is recording-N.<format>, so several never overwrite each other."""
    return {"Content-Disposition": f'attachment; filename="recording-{recording_id}.{extension}"'}


@router.get("/{recording_id}/track.geojson", responses={200: {"content": {"application/geo+json": {}}}})
def track_geojson(recording_id: SqlInt, app: App, actor: Caller, points: int | None = Query(None, ge=4, le=1_000_000)):
    """The GPS track as a GeoJSON FeatureCollection: the line (lon, lat, alt) and its start and end points."""
    return Response(
        json.dumps(recordings.track_geojson(app, actor, recording_id, points)),
        media_type="application/geo+json",
        headers=_attachment(recording_id, "geojson"),
    )


@router.get(
    "/{recording_id}/export.csv", response_class=StreamingResponse, responses={200: {"content": {"text/csv": {}}}}
)
def export_csv(
    recording_id: SqlInt,
    app: App,
    actor: Caller,
    fields: FieldList | None = Query(None, description="comma-separated columns (default: all)"),
):
    """Every sample as CSV, streamed (column names carry their units, as in FUSED_COLUMNS)."""
    return StreamingResponse(
        recordings.export_csv(app, actor, recording_id, _fields(fields)),
        media_type="text/csv",
        headers=_attachment(recording_id, "csv"),
    )


@router.get("/{recording_id}/export.gpx", responses={200: {"content": {"application/gpx+xml": {}}}})
def export_gpx(recording_id: SqlInt, app: App, actor: Caller):
    """The GPS fixes as a GPX 1.1 track (time, elevation, speed per point)."""
    return Response(
        recordings.export_gpx(app, actor, recording_id),
        media_type="application/gpx+xml",
        headers=_attachment(recording_id, "gpx"),
    )


PARQUET = "application/vnd.apache.parquet"


@router.get(
    "/{recording_id}/export.parquet",
    response_class=Response,
    responses={
        200: {
            "content": {PARQUET: {"schema": {"type": "string", "format": "binary"}}},
            "description": "Apache Parquet: one typed column per fused column",
        }
    },
)
def export_parquet(
    recording_id: SqlInt,
    app: App,
    actor: Caller,
    fields: FieldList | None = Query(None, description="comma-separated columns (default: all)"),
):
    """Every sample as Apache Parquet (float32/float64 as stored, null where unknown, utc as a
    timestamp; units in the schema metadata): read by pandas, polars, DuckDB with no decoding."""
    return Response(
        recordings.export_parquet(app, actor, recording_id, _fields(fields)),
        media_type=PARQUET,
        headers=_attachment(recording_id, "parquet"),
    )
