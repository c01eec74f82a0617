"""The trip report of a dump as a printable PDF (docs/report.md)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Response

from backend.api.common import ERRORS, App, Caller, ProfileName, SqlInt
from backend.usecases import reports

router = APIRouter(prefix="/api/dumps", tags=["reports"], responses={**ERRORS, 409: ERRORS[404]})

PDF = "application/pdf"


@router.get(
    "/{dump_id}/report.pdf",
    response_class=Response,
    responses={
        200: {"content": {PDF: {"schema": {"type": "string", "format": "binary"}}}, "description": "the report"}
    },
)
def trip_report(
    dump_id: SqlInt,
    app: App,
    actor: Caller,
    paper: Literal["a4", "letter"] = Query("a4", description="A4 or US Letter"),
    profile: ProfileName | None = Query(None, description="judge by this event profile (default: the board's)"),
):
    """The trip's report: verdict against the profile, legs, map, events with their bursts and
    reviews, the trip's charts, and the evidence that ties it to the raw dump (its SHA-256, the
    calibration, the mrec version). 409 while the dump is still being fused."""
    pdf = reports.trip_report_pdf(app, actor, dump_id, paper=paper, profile=profile)
    return Response(
        pdf, media_type=PDF, headers={"Content-Disposition": f'attachment; filename="dump-{dump_id}-report.pdf"'}
    )
