"""Liveness and what this server is serving."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter
from pydantic import BaseModel, Field

from backend.api.common import ERRORS, App, Caller
from backend.usecases import service

router = APIRouter(prefix="/api", tags=["health"], responses={401: ERRORS[401], 403: ERRORS[403]})


class WorkerInfo(BaseModel):
    id: str = Field(description="host:pid:random, the owner named on the jobs it leases")
    host: str
    pid: int
    state: Literal["starting", "ready", "waiting"] = Field(
        description="starting: importing and compiling fusion; ready: claiming jobs; waiting: for disk space, or "
        "after an error (note)"
    )
    note: str | None
    started_at: str
    seen_s_ago: float


class Health(BaseModel):
    ok: bool = Field(description="the service answers and its disk can take another upload")
    schema_version: int
    max_upload_bytes: int
    queued_jobs: int
    running_jobs: int
    failed_jobs: int
    workers_ready: int = Field(description="fusion workers ready to claim jobs (a job queued before one is waits)")
    workers: list[WorkerInfo] = Field(description="the fusion workers alive (seen in the last few seconds)")
    disk_free_bytes: int
    disk_total_bytes: int
    warnings: list[str] = Field(description="what keeps the service from its work, in sentences")
    serial_ports: list[str]


@router.get("/health", response_model=Health)
def health(app: App, actor: Caller) -> Health:
    return Health(**service.health(app, actor))
