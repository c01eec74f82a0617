"""Raw dumps: upload (streamed, hashed, deduplicated), list, inspect, download, reprocess."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator

from fastapi import APIRouter, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, JSONResponse
from pydantic import BaseModel, ConfigDict, Field
from python_multipart.multipart import MultipartParser, parse_options_header

from backend import intake
from backend.api.common import (
    ERRORS,
    ApiError,
    App,
    Caller,
    ErrorResponse,
    EventCounts,
    ProfileName,
    SqlInt,
    SqlOffset,
    event_counts,
)
from backend.api.jobs import Job, job_model
from backend.errors import ServiceError, disk_full_error, storage_full
from backend.permissions import Resource
from backend.settings import Settings
from backend.usecases import dumps, trips

router = APIRouter(prefix="/api/dumps", tags=["dumps"], responses=ERRORS)


class Dump(BaseModel):
    id: int
    sha256: str
    size_bytes: int
    received_at: str
    source: str  # upload | serial
    filename: str | None
    board_serial: int | None
    fleet_id: int = Field(description="its board's fleet (the uploader's where it names no board)")
    status: str  # queued | processing | ready | failed
    parse_report: dict
    recording_ids: list[int]
    trip_verdict: str | None = Field(
        description="pass, fail or undetermined for the board's profile; null: no trip yet"
    )
    trip_profile: str | None
    transport_profile: ProfileName | None = Field(
        None, description="the dump's own event profile over its board's (null: the board's applies)"
    )
    trip_error: str | None = Field(description="why the dump has no trip report (detection failed, no records)")
    event_counts: EventCounts
    events_unreviewed: int


class UploadResult(BaseModel):
    duplicate: bool  # True: these bytes were already here; nothing new was stored
    dump: Dump
    job: Job
    salvage: dict  # {"complete": bool, "lost": [sentences], "warnings": [...]}


class Rejected(BaseModel):
    id: int
    sha256: str
    size_bytes: int
    first_received_at: str
    last_received_at: str
    times_received: int
    filename: str | None
    code: str
    message: str
    fleet_id: int = Field(description="the uploader's fleet, whose admins see this refused upload")


def dump_model(row: dict) -> Dump:
    return Dump(
        id=row["id"],
        sha256=row["sha256"],
        size_bytes=row["size_bytes"],
        received_at=row["received_at"],
        source=row["source"],
        filename=row["filename"],
        board_serial=row["board_serial"],
        fleet_id=row["fleet_id"],
        status=row["status"],
        parse_report=row["parse_report"],
        recording_ids=row["recording_ids"],
        trip_verdict=row.get("trip_verdict"),
        trip_profile=row.get("trip_profile"),
        transport_profile=row.get("transport_profile"),
        trip_error=row.get("trip_error"),
        event_counts=event_counts(row),
        events_unreviewed=int(row.get("events_unreviewed") or 0),
    )


class _FilePart:
    """Streaming multipart parser: the first part with a filename goes straight to a Receiver."""

    def __init__(self, settings: Settings):
        self.settings = settings
        self.receiver: intake.Receiver | None = None
        self.filename: str | None = None
        self.done = False
        self._in_file = False
        self._field = b""
        self._value = b""
        self._headers: dict[bytes, bytes] = {}

    def callbacks(self) -> dict:
        def on_part_begin():
            self._headers = {}

        def on_header_field(data, start, end):
            self._field += data[start:end]

        def on_header_value(data, start, end):
            self._value += data[start:end]

        def on_header_end():
            self._headers[self._field.lower()] = self._value
            self._field, self._value = b"", b""

        def on_headers_finished():
            _, params = parse_options_header(self._headers.get(b"content-disposition", b""))
            fname = params.get(b"filename")
            self._in_file = fname is not None and self.receiver is None and not self.done
            if self._in_file:
                self.filename = fname.decode("utf-8", "replace").replace("\\", "/").rsplit("/", 1)[-1] or None
                self.receiver = intake.Receiver(self.settings)

        def on_part_data(data, start, end):
            if self._in_file:
                self.receiver.write(bytes(data[start:end]))

        def on_part_end():
            if self._in_file:
                self._in_file = False
                self.done = True

        return dict(
            on_part_begin=on_part_begin,
            on_header_field=on_header_field,
            on_header_value=on_header_value,
            on_header_end=on_header_end,
            on_headers_finished=on_headers_finished,
            on_part_data=on_part_data,
            on_part_end=on_part_end,
        )


async def _chunks(request: Request, idle_s: float) -> AsyncIterator[bytes]:
    """The request body, refusing one that sends nothing for `idle_s` (a stalled upload held
    its temporary file, and a worker thread, for ever)."""
    stream = request.stream().__aiter__()
    while True:
        try:
            async with asyncio.timeout(idle_s):
                chunk = await anext(stream)
        except StopAsyncIteration:
            return
        except TimeoutError:
            raise ApiError(
                408, "upload_stalled", f"the upload sent nothing for {idle_s:g} s and was dropped; nothing was stored"
            ) from None
        yield chunk


async def _receive_upload(request: Request, settings: Settings) -> tuple[intake.Received, str | None]:
    ctype, params = parse_options_header(request.headers.get("content-type", ""))
    if ctype != b"multipart/form-data" or b"boundary" not in params:
        raise ApiError(
            415, "not_multipart", "send the dump as multipart/form-data with a file field (e.g. curl -F file=@dump.bin)"
        )
    length = request.headers.get("content-length")
    if length and length.isdigit() and int(length) > settings.max_upload_bytes + 64 * 1024:
        raise intake.TooLarge(settings.max_upload_bytes)
    part = _FilePart(settings)
    try:
        parser = MultipartParser(params[b"boundary"], part.callbacks())  # refuses a boundary it cannot use
        async for chunk in _chunks(request, settings.upload_idle_s):
            parser.write(chunk)
        parser.finalize()
    except BaseException as exc:
        if part.receiver is not None:
            part.receiver.abort()
        if isinstance(exc, Exception) and storage_full(exc):
            raise disk_full_error() from None
        if isinstance(exc, Exception) and not isinstance(exc, ServiceError):
            raise ApiError(
                400, "bad_multipart", f"the upload could not be read as multipart form data: {exc}"
            ) from None
        raise
    if part.receiver is None:
        raise ApiError(400, "no_file", "the form has no file field: attach the dump as a file")
    if not part.done:
        part.receiver.abort()
        raise ApiError(400, "truncated_upload", "the upload ended before the file did")
    return part.receiver.finish(), part.filename


@router.post(
    "",
    status_code=201,
    response_model=UploadResult,
    responses={
        200: {"model": UploadResult, "description": "duplicate: the same bytes were uploaded before"},
        408: {"model": ErrorResponse, "description": "the upload stalled (no bytes for the body timeout)"},
        413: {"model": ErrorResponse, "description": "larger than the upload limit or the chip"},
        415: {"model": ErrorResponse, "description": "not multipart/form-data"},
        403: {
            "model": ErrorResponse,
            "description": "the dump's board is in a fleet where you may not upload (the bytes are kept under rejected/)",
        },
        422: {"model": ErrorResponse, "description": "not a readable dump (the bytes are kept under rejected/)"},
        507: {"model": ErrorResponse, "description": "the server's disk is full: nothing was stored"},
    },
    # The body is read by a streaming parser (the file goes to disk as it arrives), so FastAPI
    # does not see it: its schema is written here. Any field name is taken, the first with a filename.
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {
                "multipart/form-data": {
                    "schema": {
                        "type": "object",
                        "required": ["file"],
                        "properties": {
                            "file": {
                                "type": "string",
                                "format": "binary",
                                "description": "the flash image, as read from the board",
                            }
                        },
                    }
                }
            },
        }
    },
)
async def upload_dump(request: Request, app: App, actor: Caller):
    """Upload one flash dump (multipart field of any name, with a filename).

    201: a new dump, its fusion job queued. 200: these bytes were already uploaded; the
    existing dump and its latest job. 422: not a readable dump; 403: a dump of a board in a
    fleet where you may not upload (either way the bytes are kept under rejected/ for
    forensics, listed for your fleet's admins; nothing else changes). A damaged but readable dump is
    accepted, and `salvage.lost` says what could not be recovered.
    """
    app.permissions.require(actor, "dump.upload", Resource("dump"))  # before any byte is read
    received, filename = await _receive_upload(request, app.settings)
    result = await run_in_threadpool(dumps.accept_received, app, actor, received, filename=filename, source="upload")
    if result.status == "rejected":
        status = {"empty": 400, "not_your_board": 403}.get(result.error["code"], 422)
        raise ApiError(status, result.error["code"], result.error["message"], looks_like=result.error.get("looks_like"))
    body = UploadResult(
        duplicate=result.status == "duplicate",
        dump=dump_model(result.dump),
        job=job_model(result.job),
        salvage=result.salvage,
    )
    return JSONResponse(body.model_dump(), status_code=200 if body.duplicate else 201)


@router.get("", response_model=list[Dump])
def list_dumps(
    app: App,
    actor: Caller,
    board: SqlInt | None = Query(None, description="board serial"),
    limit: int = Query(500, ge=1, le=5000),
    offset: SqlOffset = 0,
) -> list[Dump]:
    return [dump_model(r) for r in dumps.list_dumps(app, actor, board, limit=limit, offset=offset)]


@router.get("/rejected", response_model=list[Rejected])
def list_rejected(app: App, actor: Caller) -> list[Rejected]:
    """Uploads that were not readable dumps; their bytes are kept under rejected/ in the data dir."""
    return [Rejected(**r) for r in dumps.list_rejected(app, actor)]


@router.get("/{dump_id}", response_model=Dump)
def get_dump(dump_id: SqlInt, app: App, actor: Caller) -> Dump:
    return dump_model(dumps.get_dump(app, actor, dump_id))


class DumpPatch(BaseModel):
    """Only the fields given change."""

    model_config = ConfigDict(extra="forbid", strict=True)

    transport_profile: ProfileName | None = Field(
        None, description="the dump's own event profile, over its board's; its stored trip is judged again"
    )
    clear_transport_profile: bool = Field(False, description="true: its board's profile applies again")


@router.patch("/{dump_id}", response_model=Dump)
def patch_dump(dump_id: SqlInt, patch: DumpPatch, app: App, actor: Caller) -> Dump:
    """Set or clear the dump's own event profile (an admin of its fleet; audited). Its stored
    trip is graded again for the profile that now applies, without detecting again."""
    if patch.clear_transport_profile:
        return dump_model(trips.set_dump_profile(app, actor, dump_id, None))
    if patch.transport_profile is not None:
        return dump_model(trips.set_dump_profile(app, actor, dump_id, patch.transport_profile))
    return dump_model(dumps.get_dump(app, actor, dump_id))


@router.delete("/{dump_id}", status_code=204, responses={409: ERRORS[404]})
def delete_dump(dump_id: SqlInt, app: App, actor: Caller) -> Response:
    """The dump is deleted with its recordings, jobs and raw bytes (an admin of its fleet; audited).
    A dump being fused right now is 409: try again when its job has ended."""
    dumps.delete_dump(app, actor, dump_id)
    return Response(status_code=204)


@router.get("/{dump_id}/raw", response_class=FileResponse)
def download_raw(dump_id: SqlInt, app: App, actor: Caller):
    """The dump's bytes exactly as received."""
    path, name = dumps.raw_file(app, actor, dump_id)
    return FileResponse(path, media_type="application/octet-stream", filename=name)


@router.get("/{dump_id}/jobs", response_model=list[Job])
def dump_jobs(dump_id: SqlInt, app: App, actor: Caller) -> list[Job]:
    return [job_model(r) for r in dumps.dump_jobs(app, actor, dump_id)]


@router.post("/{dump_id}/reprocess", status_code=202, response_model=Job)
def reprocess(dump_id: SqlInt, app: App, actor: Caller) -> Job:
    """Fuse the dump again (e.g. with its board's current calibration); its results are replaced atomically."""
    return job_model(dumps.reprocess_dump(app, actor, dump_id))
