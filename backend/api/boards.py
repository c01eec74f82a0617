"""Boards of the fleet and their calibrations; a new calibration reprocesses the board's dumps."""

from __future__ import annotations

import json
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Query
from pydantic import BaseModel, ConfigDict, Field, WithJsonSchema

from backend.api.calibration_schema import CALIBRATION_JSON_SCHEMA
from backend.api.common import (
    ERRORS,
    App,
    Caller,
    EventCounts,
    FreeText,
    OneLine,
    ProfileName,
    ShortText,
    SqlInt,
    event_counts,
)
from backend.times import ms_to_iso
from backend.usecases import boards, calibrations
from backend.usecases.trips import DEFAULT_PROFILE

router = APIRouter(prefix="/api/boards", tags=["boards"], responses=ERRORS)


class StatusOut(BaseModel):
    state: Literal["never", "due", "ok"] = Field(
        description="never: nominal datasheet values (uncalibrated); due: older than its fleet's interval"
    )
    calibrated_at: str | None
    due_at: str | None
    interval_days: float = Field(description="its fleet's calibration interval (else the service's)")


class Board(BaseModel):
    serial: int
    fleet_id: int = Field(description="the fleet it belongs to: the caller's role there decides what they may do to it")
    name: str | None
    notes: str
    created_at: str
    last_seen_at: str | None
    calibration_id: int | None
    calibration_version: int | None  # None: never calibrated, nominal datasheet scale factors in use
    measures_airspeed: bool  # a pitot is fitted: its airspeed is shown (else null in series and exports)
    n_recordings: int
    n_dumps: int
    last_dump_id: int | None
    last_dump_at: str | None
    last_recorded_utc: str | None
    transport_profile: ProfileName = Field(
        description="the event profile its trips are judged by (transport.profiles; default standard)"
    )
    transport_profile_set: bool = Field(description="false: the default profile, none set on the board")
    event_counts: EventCounts = Field(
        description="its trips' events by severity, each trip for its profile (its dump's own, else the board's)"
    )
    events_unreviewed: int
    trips_failed: int = Field(description="trips whose verdict is fail")
    calibration_status: StatusOut = Field(description="calibrated, due or never, by its fleet's interval")


class BoardPatch(BaseModel):
    """Only the fields given change. Names are one printable line of at most 80 characters;
    notes at most 4000 characters (line breaks allowed)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    name: OneLine | None = None
    notes: FreeText | None = None
    measures_airspeed: bool | None = None
    transport_profile: ProfileName | None = Field(
        None, description="the board's event profile; its stored trips are judged again (no detection)"
    )
    clear_transport_profile: bool = Field(False, description="true: back to the default profile")


class CalibrationOut(BaseModel):
    id: int
    board_serial: int
    version: int
    note: str
    created_at: str
    calibration: dict[str, Any]


class CalibrationPut(BaseModel):
    calibration: CalibrationOut
    reprocess_job_ids: list[int]


def _board(row: dict) -> Board:
    return Board(
        serial=row["serial"],
        fleet_id=row["fleet_id"],
        name=row["name"],
        notes=row["notes"],
        created_at=row["created_at"],
        last_seen_at=row["last_seen_at"],
        calibration_id=row["calibration_id"],
        calibration_version=row["calibration_version"],
        measures_airspeed=bool(row["measures_airspeed"]),
        n_recordings=row["n_recordings"],
        n_dumps=row["n_dumps"],
        last_dump_id=row["last_dump_id"],
        last_dump_at=row["last_dump_at"],
        last_recorded_utc=ms_to_iso(row["last_recorded_utc_ms"]),
        transport_profile=row["transport_profile"] or DEFAULT_PROFILE,
        transport_profile_set=row["transport_profile"] is not None,
        event_counts=event_counts(row),
        events_unreviewed=row["events_unreviewed"],
        trips_failed=row["trips_failed"],
        calibration_status=StatusOut(**row["calibration_status"]),
    )


def _calibration(row: dict, serial: int) -> CalibrationOut:
    return CalibrationOut(
        id=row["id"],
        board_serial=serial,
        version=row["version"],
        note=row["note"],
        created_at=row["created_at"],
        calibration=json.loads(row["calibration"]),
    )


@router.get("", response_model=list[Board])
def list_boards(app: App, actor: Caller) -> list[Board]:
    return [_board(r) for r in boards.list_boards(app, actor)]


@router.get("/{serial}", response_model=Board)
def get_board(serial: SqlInt, app: App, actor: Caller) -> Board:
    return _board(boards.get_board(app, actor, serial))


@router.patch("/{serial}", response_model=Board)
def patch_board(serial: SqlInt, patch: BoardPatch, app: App, actor: Caller) -> Board:
    return _board(
        boards.edit_board(
            app,
            actor,
            serial,
            name=patch.name,
            notes=patch.notes,
            measures_airspeed=patch.measures_airspeed,
            transport_profile="" if patch.clear_transport_profile else patch.transport_profile,
        )
    )


@router.get("/{serial}/calibrations", response_model=list[CalibrationOut])
def list_calibrations(serial: SqlInt, app: App, actor: Caller) -> list[CalibrationOut]:
    return [_calibration(r, serial) for r in calibrations.list_calibrations(app, actor, serial)]


@router.get("/{serial}/calibration", response_model=CalibrationOut)
def get_current_calibration(serial: SqlInt, app: App, actor: Caller) -> CalibrationOut:
    return _calibration(calibrations.current_calibration(app, actor, serial), serial)


@router.put("/{serial}/calibration", response_model=CalibrationPut)
def put_calibration(
    serial: SqlInt,
    app: App,
    actor: Caller,
    calibration: Annotated[
        dict[str, Any],
        WithJsonSchema(CALIBRATION_JSON_SCHEMA),
        Body(description="A calibration as written by fusion.calibration.Calibration.to_json"),
    ],
    note: Annotated[ShortText, Query(description="why this calibration (shown in the history)")] = "",
    reprocess: bool = Query(True, description="queue every dump of the board for fusion with the new calibration"),
) -> CalibrationPut:
    """Store a new calibration version for the board and make it current."""
    row, job_ids = calibrations.install_calibration(app, actor, serial, calibration, note=note, reprocess=reprocess)
    return CalibrationPut(calibration=_calibration(row, serial), reprocess_job_ids=job_ids)
