"""Fusion jobs: their state, and their progress pushed to browsers as server-sent events
(`event: job` with a Job, then `event: end` with a JobsEnd; both models are in
/openapi.json). Following the jobs is a use case (backend/usecases/jobs.py).
"""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Query, Request
from fastapi.responses import StreamingResponse
from pydantic import BaseModel

from backend.api.common import ERRORS, App, Caller, SqlInt
from backend.usecases import jobs

router = APIRouter(prefix="/api/jobs", tags=["jobs"], responses=ERRORS)

KEEPALIVE_S = 15.0
# up to 18 digits each: always inside SQLite's 64-bit integers (a 20-digit id overflowed the driver)
IDS_PATTERN = r"^[0-9]{1,18}(,[0-9]{1,18})*$"


class Job(BaseModel):
    id: int
    kind: str
    dump_id: int
    reason: str  # upload | reprocess | calibration
    state: str  # queued | running | done | failed
    stage: str  # queued, claimed, parse, fuse, events, store, done, failed
    percent: float
    attempts: int
    error: str | None
    result: dict | None  # when done: {"recording_ids": [...], "n_samples": ...}
    created_at: str
    started_at: str | None
    finished_at: str | None
    updated_at: str


class JobsEnd(BaseModel):
    """The last server-sent event of a stream of listed jobs: all of them are done or failed."""

    ids: list[int]


def job_model(row: dict) -> Job:
    result = row.get("result")
    return Job(
        id=row["id"],
        kind=row["kind"],
        dump_id=row["dump_id"],
        reason=row["reason"],
        state=row["state"],
        stage=row["stage"],
        percent=row["percent"],
        attempts=row["attempts"],
        error=row["error"],
        result=result,
        created_at=row["created_at"],
        started_at=row["started_at"],
        finished_at=row["finished_at"],
        updated_at=row["updated_at"],
    )


@router.get("", response_model=list[Job])
def list_jobs(
    app: App,
    actor: Caller,
    state: str | None = Query(None, pattern="^(queued|running|done|failed)$"),
    limit: int = Query(200, ge=1, le=5000),
) -> list[Job]:
    return [job_model(r) for r in jobs.list_jobs(app, actor, state, limit)]


def _sse(event: str, model: BaseModel) -> bytes:
    return f"event: {event}\ndata: {model.model_dump_json()}\n\n".encode()


async def _stream(request: Request, follow, ids: list[int] | None):
    """Send each job as `event: job` when it changes; with ids, `event: end` once all are final."""
    yield b"retry: 1000\n\n"
    loop = asyncio.get_running_loop()
    last_beat = loop.time()
    async for changed, final in follow:
        for row in changed:
            yield _sse("job", job_model(row))
        if final:
            yield _sse("end", JobsEnd(ids=ids))
            return
        if loop.time() - last_beat > KEEPALIVE_S:
            last_beat = loop.time()
            yield b": keep-alive\n\n"
        if await request.is_disconnected():
            return


_SSE_HEADERS = {"Cache-Control": "no-cache", "X-Accel-Buffering": "no"}


@router.get(
    "/events",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}}, "description": "`event: job` per change"}},
)
async def job_events(
    request: Request,
    app: App,
    actor: Caller,
    ids: str | None = Query(
        None, pattern=IDS_PATTERN, examples=["1,2,3"], description="comma-separated job ids; all when omitted"
    ),
):
    """Server-sent events for many jobs on one connection (browsers allow few connections per host).

    With `ids`: each listed job's state on connect and on every change, then `event: end`
    when all are done or failed. Without: every job that changes from now on, until the client leaves.
    """
    id_list = None
    if ids:
        id_list = sorted({int(x) for x in ids.split(",")})  # the pattern let only ids through
    follow = jobs.follow_jobs(app, actor, id_list)
    return StreamingResponse(_stream(request, follow, id_list), media_type="text/event-stream", headers=_SSE_HEADERS)


@router.get("/{job_id}", response_model=Job)
def get_job(job_id: SqlInt, app: App, actor: Caller) -> Job:
    return job_model(jobs.get_job(app, actor, job_id))


@router.get(
    "/{job_id}/events",
    response_class=StreamingResponse,
    responses={
        200: {"content": {"text/event-stream": {}}, "description": "`event: job` per change, then `event: end`"}
    },
)
async def one_job_events(job_id: SqlInt, request: Request, app: App, actor: Caller):
    """Server-sent events for one job: its state now and at every change, then `event: end`."""
    follow = jobs.follow_jobs(app, actor, [job_id])
    return StreamingResponse(_stream(request, follow, [job_id]), media_type="text/event-stream", headers=_SSE_HEADERS)
