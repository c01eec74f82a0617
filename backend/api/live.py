"""Live boards over their serial ports: list, connect, stream, watch, download the flash.

- `GET  /api/live/ports`: detected ports (serial.tools.list_ports) and configured ones.
- `GET  /api/live/sessions`, `POST /api/live/sessions {port}`, `GET|DELETE /api/live/sessions/{id}`.
- `POST /api/live/sessions/{id}/stream {rate_hz}` (5-100 Hz), `DELETE .../stream`.
- `POST /api/live/sessions/{id}/flash`: download the board's flash in the background,
  progress pushed; the dump then takes the upload path (stored raw, deduplicated, fused).
- `WS   /api/live/ws[?session=id]`: status, fused samples and flash progress as JSON
  (the models of backend/live/messages.py, listed in /openapi.json).
"""

from __future__ import annotations

import contextlib

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field

from backend.api.common import ERRORS, App, Caller, get_actor, get_application, until_first_returns
from backend.errors import ServiceError
from backend.live.messages import FlashStatus, LiveStatus, SamplesBatch, SessionsMessage
from backend.live.session import RATE_MAX_HZ, RATE_MIN_HZ
from backend.usecases import live

router = APIRouter(tags=["live"], responses={**ERRORS, 409: ERRORS[404], 502: ERRORS[404]})

CLOSE_FORBIDDEN = 4403  # WebSocket close code: the permission check refused


class PortInfo(BaseModel):
    port: str = Field(description="what to connect: a device path or a pyserial URL")
    description: str = ""
    hwid: str = ""
    source: str = Field("system", description="system | configured | emulated | typed")
    available: bool = True
    in_use: bool = Field(False, description="a live session is open on it (another fleet's: no session id)")
    session_id: str | None = Field(None, description="the live session on this port, if it is one of your fleets'")


class ConnectRequest(BaseModel):
    port: str = Field(min_length=1, max_length=512, description="a device path such as /dev/ttyUSB0, or a pyserial URL")


class StreamRequest(BaseModel):
    rate_hz: float = Field(ge=RATE_MIN_HZ, le=RATE_MAX_HZ, description="record rate, 5 to 100 Hz")


def _status(status: LiveStatus) -> JSONResponse:
    return JSONResponse(status.model_dump(mode="json", exclude_unset=True))


_STATUS = dict(response_model=LiveStatus, response_model_exclude_unset=True)


@router.get("/api/live/ports", response_model=list[PortInfo])
def list_ports(app: App, actor: Caller) -> list[PortInfo]:
    return [PortInfo(**p) for p in live.list_ports(app, actor)]


@router.get("/api/live/sessions", response_model=list[LiveStatus], response_model_exclude_unset=True)
def list_sessions(app: App, actor: Caller) -> list[LiveStatus]:
    return live.list_sessions(app, actor)


@router.post(
    "/api/live/sessions", status_code=201, responses={200: {"description": "the port was connected already"}}, **_STATUS
)
async def connect(body: ConnectRequest, app: App, actor: Caller):
    """Open the port and identify the board: 201 with the new session's status; 200 with
    the existing session if this port is connected already."""
    session, created = await run_in_threadpool(live.connect_board, app, actor, body.port)
    response = _status(session.status())
    response.status_code = 201 if created else 200
    return response


@router.get("/api/live/sessions/{session_id}", **_STATUS)
def session_status(session_id: str, app: App, actor: Caller) -> LiveStatus:
    return live.get_session(app, actor, session_id).status()


@router.delete("/api/live/sessions/{session_id}", status_code=204)
async def disconnect(session_id: str, app: App, actor: Caller) -> None:
    await run_in_threadpool(live.disconnect_board, app, actor, session_id)


@router.post("/api/live/sessions/{session_id}/stream", **_STATUS)
async def start_stream(session_id: str, body: StreamRequest, app: App, actor: Caller) -> LiveStatus:
    return await run_in_threadpool(live.start_stream, app, actor, session_id, body.rate_hz)


@router.delete("/api/live/sessions/{session_id}/stream", **_STATUS)
async def stop_stream(session_id: str, app: App, actor: Caller) -> LiveStatus:
    return await run_in_threadpool(live.stop_stream, app, actor, session_id)


@router.post("/api/live/sessions/{session_id}/flash", status_code=202, **_STATUS)
async def download_flash(session_id: str, app: App, actor: Caller) -> LiveStatus:
    return await run_in_threadpool(live.start_flash_download, app, actor, session_id)


@router.get("/api/live/sessions/{session_id}/flash", response_model=FlashStatus)
def flash_progress(session_id: str, app: App, actor: Caller) -> dict:
    return live.flash_progress(app, actor, session_id)


@router.websocket("/api/live/ws")
async def live_socket(ws: WebSocket) -> None:
    """A snapshot first (sessions and their last minute of samples), then every message.
    Refused by the permission check: accepted, then closed with code 4403."""
    app = get_application(ws)
    topic = ws.query_params.get("session") or "*"
    await ws.accept()
    try:
        sub, sessions = live.watch(app, get_actor(ws), topic)
    except ServiceError as exc:
        await ws.close(code=CLOSE_FORBIDDEN if exc.status == 403 else 4000 + exc.status, reason=exc.message[:120])
        return
    try:
        await ws.send_text(SessionsMessage(sessions=[s.status() for s in sessions]).to_json())
        for s in sessions:
            rows = list(s.recent)
            if rows:
                # the wire rows the worker sent, serialised as it does: 60 s at 100 Hz is 12 ms of the
                # event loop's time, 59 ms through a model per row (docs/benchmarks/live.md)
                await ws.send_text(SamplesBatch(s.id, rows, replay=True).to_json())

        async def drain_client() -> None:
            while True:
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    return

        async def forward() -> None:
            while True:
                await ws.send_text(await sub.get())

        await until_first_returns(drain_client(), forward())
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        app.live.hub.unsubscribe(sub)
        with contextlib.suppress(RuntimeError, WebSocketDisconnect):
            await ws.close()
