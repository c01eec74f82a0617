"""A board's calibration history (docs/calibration.md): every version with its fit figures and
whether one is due, rolling back to an earlier version, and comparing two versions."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Path, Query
from pydantic import BaseModel, Field

from backend.api.boards import CalibrationPut, StatusOut, _calibration
from backend.api.common import ERRORS, App, Caller, SqlInt
from backend.usecases import calibration_history as history

router = APIRouter(prefix="/api/boards", tags=["calibrations"], responses=ERRORS)
CONFLICT = {409: ERRORS[404]}  # the same error body

Vector = list[float]
Matrix = list[list[float]]


class PartOut(BaseModel):
    """One part's transfer x_calibrated = J x_nominal + E (eq. 1); null where not stored."""

    J: Matrix | None
    E: Vector | None


class FitFigures(BaseModel):
    """The fit's figures as `mrec calibrate` recorded them (null: not fitted, or a file installed without them)."""

    acc_residual_max_deg: float | None = Field(description="largest face residual of the six-position fit, as an angle")
    acc_face_error_max_deg: float | None = Field(description="largest leave-one-out face error")
    gyro_residual_max_deg: float | None
    gyro_bias_dps: Vector | None
    mag_residual_rms_ut: float | None
    temp_c: float | None = Field(description="the board's temperature during the session")
    verdict: str | None
    method: str | None


class VersionOut(BaseModel):
    id: int
    version: int
    created_at: str
    note: str
    current: bool
    parts: dict[Literal["acc", "gyro", "mag"], PartOut]
    fit: FitFigures


class HistoryOut(BaseModel):
    board_serial: int
    status: StatusOut
    versions: list[VersionOut]


class PartChange(BaseModel):
    J_max_change: float
    J_change: Matrix
    E_max_change: float
    E_change: Vector
    E_unit: str


class ComparisonOut(BaseModel):
    board_serial: int
    a: int
    b: int
    parts: dict[Literal["acc", "gyro", "mag"], PartChange]
    fit_a: FitFigures
    fit_b: FitFigures


class RollBack(BaseModel):
    reprocess: bool = Field(True, description="reprocess the board's dumps with it (default)")


@router.get("/{serial}/calibration-history", response_model=HistoryOut)
def calibration_history(serial: SqlInt, app: App, actor: Caller) -> HistoryOut:
    """Every calibration version of the board, oldest first, and whether a new one is due."""
    return HistoryOut(**history.calibration_history(app, actor, serial))


@router.get("/{serial}/calibrations/compare", response_model=ComparisonOut)
def compare_calibrations(
    serial: SqlInt,
    app: App,
    actor: Caller,
    a: int = Query(..., ge=1, le=1_000_000, description="the earlier version"),
    b: int = Query(..., ge=1, le=1_000_000, description="the later version"),
) -> ComparisonOut:
    """What changed from version a to version b, per part."""
    return ComparisonOut(**history.compare(app, actor, serial, a, b))


@router.post("/{serial}/calibrations/{version}/roll-back", response_model=CalibrationPut, responses=CONFLICT)
def roll_back(
    serial: SqlInt,
    version: Annotated[int, Path(ge=1, le=1_000_000)],
    app: App,
    actor: Caller,
    body: RollBack | None = None,
) -> CalibrationPut:
    """Make an earlier version current again (installed as a new version that says so); the
    board's dumps are reprocessed with it. 409 when that version is the current one."""
    row, jobs = history.roll_back(app, actor, serial, version, reprocess=True if body is None else body.reprocess)
    return CalibrationPut(calibration=_calibration(row, serial), reprocess_job_ids=jobs)
