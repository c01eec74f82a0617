"""The viser 3D view through the backend's own origin and port.

- `GET /viewer/`: viser's self-contained client page (framed by the recording page), with the
  script that lets it draw only when something changed (backend/viewer/client.py).
- `WS /viewer/ws/{token}`: relayed byte for byte to that session's viser server on 127.0.0.1.
- `POST /api/viewer/sessions`: open a 3D view of a recording; `DELETE .../{token}` closes it.
- `PUT /api/viewer/sessions/{token}/highlight`: show the face an event struck on the model.
- `PUT /api/viewer/sessions/{token}/cursor` and `WS .../{token}/cursor`: move the model to a
  time of the recording (the WebSocket is what the page uses while scrubbing or playing).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math

import websockets
import websockets.asyncio.client
from fastapi import APIRouter, HTTPException, WebSocket, WebSocketDisconnect
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response
from pydantic import BaseModel, Field
from starlette.websockets import WebSocketState

from backend.api.common import ERRORS, App, Caller, SqlInt, get_actor, get_application, until_first_returns
from backend.errors import ServiceError
from backend.usecases import viewer
from backend.viewer.client import client_page, client_page_csp
from backend.viewer.sessions import RELAY_KEY_HEADER

router = APIRouter(tags=["viewer"], responses=ERRORS)  # every error in the one shape, 422 included

CLOSE_UNKNOWN_SESSION = 4404  # WebSocket close code: no such viewer session
CLOSE_FORBIDDEN = 4403  # WebSocket close code: the permission check refused
CLOSE_UNAUTHORIZED = 4401  # WebSocket close code: no credentials (sign in first)


class SessionRequest(BaseModel):
    recording_id: SqlInt


class SessionInfo(BaseModel):
    token: str
    recording_id: int
    client_path: str = Field(description="the viser page; add ?websocket=<ws_path as ws:// URL>")
    ws_path: str
    cursor_ws_path: str
    t_start_s: float
    t_end_s: float
    speed_min_mps: float
    speed_max_mps: float
    model_length_m: float
    extent_m: float
    gaps_s: list[list[float]] = Field(description="[from, to] seconds with no samples (records lost in damaged pages)")


class Cursor(BaseModel):
    t_s: float
    follow: bool | None = Field(None, description="cameras follow the model (kept until changed)")
    focus: bool = Field(False, description="bring the cameras close to the model at t_s (an event's replay)")


class Pose(BaseModel):
    t_s: float
    position_m: list[float] = Field(description="east, north, up")
    wxyz: list[float]


class Highlight(BaseModel):
    face: str | None = Field(
        None,
        max_length=40,
        description='the face to show in red, as events name it ("bottom (-Z)"), its axis ("-Z") or word; null clears',
    )


def _info(session, recording_id: int) -> SessionInfo:
    scene = session.scene
    return SessionInfo(
        token=session.token,
        recording_id=recording_id,
        client_path="/viewer/",
        ws_path=f"/viewer/ws/{session.token}",
        cursor_ws_path=f"/api/viewer/sessions/{session.token}/cursor",
        t_start_s=float(scene.track.t_s[0]),
        t_end_s=float(scene.track.t_s[-1]),
        speed_min_mps=scene.speed_range_mps[0],
        speed_max_mps=scene.speed_range_mps[1],
        model_length_m=scene.model_length_m,
        extent_m=scene.extent_m,
        gaps_s=[[a, b] for a, b in scene.track.gaps()],
    )


@router.get("/viewer/", include_in_schema=False)
def viser_client() -> Response:
    return Response(
        client_page(),
        media_type="text/html",
        headers={"Cache-Control": "no-cache", "Content-Security-Policy": client_page_csp()},
    )


@router.post("/api/viewer/sessions", response_model=SessionInfo, status_code=201)
async def open_session(body: SessionRequest, app: App, actor: Caller) -> SessionInfo:
    session = await run_in_threadpool(viewer.open_recording_view, app, actor, body.recording_id)
    return _info(session, body.recording_id)


@router.delete("/api/viewer/sessions/{token}", status_code=204)
def close_session(token: str, app: App, actor: Caller) -> None:
    viewer.close_view(app, actor, token)


@router.put("/api/viewer/sessions/{token}/cursor", response_model=Pose)
def move_cursor(token: str, cursor: Cursor, app: App, actor: Caller) -> Pose:
    if not math.isfinite(cursor.t_s):
        viewer.get_view(app, actor, token)  # an unknown session is 404 first
        raise HTTPException(status_code=422, detail="t_s must be a finite number of seconds")
    t_s, position, wxyz = viewer.move_cursor(app, actor, token, cursor.t_s, cursor.follow, cursor.focus)
    return Pose(t_s=t_s, position_m=[float(v) for v in position], wxyz=[float(v) for v in wxyz])


@router.put("/api/viewer/sessions/{token}/highlight", response_model=Highlight)
def highlight(token: str, body: Highlight, app: App, actor: Caller) -> Highlight:
    """The struck face of the event being replayed, highlighted on the model (422 for a name
    that is not a face of the box)."""
    return Highlight(face=viewer.highlight_face(app, actor, token, body.face))


async def _view_or_refuse(ws: WebSocket, token: str):
    """The view for this socket, or None after accepting and closing with our code and a
    reason (no such session: 4404; refused: 4403), so a client can tell why."""
    try:
        return viewer.get_view(get_application(ws), get_actor(ws), token)
    except ServiceError as exc:
        await ws.accept()
        code = {403: CLOSE_FORBIDDEN, 401: CLOSE_UNAUTHORIZED}.get(exc.status, CLOSE_UNKNOWN_SESSION)
        reason = {CLOSE_FORBIDDEN: "not allowed", CLOSE_UNAUTHORIZED: "sign in first"}.get(
            code, "no such viewer session (closed after being idle?)"
        )
        await ws.close(code=code, reason=reason)
        return None


@router.websocket("/api/viewer/sessions/{token}/cursor")
async def cursor_stream(ws: WebSocket, token: str) -> None:
    """Messages {"t_s": seconds, "follow": bool (optional), "focus": true (optional: the
    cameras come close to the model, an event's replay)}; only the newest time waiting is
    applied, so a fast scrub never queues up stale poses (a focus waiting is kept)."""
    session = await _view_or_refuse(ws, token)
    if session is None:
        return
    await ws.accept()
    session.connections += 1
    latest: dict = {}
    wake = asyncio.Event()

    async def receive() -> None:
        while True:
            text = await ws.receive_text()
            try:
                message = json.loads(text)
                t_s = float(message["t_s"])
            except (ValueError, KeyError, TypeError):
                continue
            if math.isfinite(t_s):
                latest["t_s"] = t_s
                if isinstance(message.get("follow"), bool):
                    latest["follow"] = message["follow"]
                if message.get("focus") is True:
                    latest["focus"] = True
                wake.set()

    async def apply() -> None:
        while True:
            await wake.wait()
            wake.clear()
            session.touch()
            session.scene.set_time(latest["t_s"], latest.pop("follow", None), latest.pop("focus", False))

    try:
        await until_first_returns(receive(), apply())
    finally:
        session.connections -= 1
        session.touch()


@router.websocket("/viewer/ws/{token}")
async def relay(ws: WebSocket, token: str) -> None:
    """Pipe the viser client's WebSocket to the session's viser server and back."""
    session = await _view_or_refuse(ws, token)
    if session is None:
        return
    offered = ws.scope.get("subprotocols") or []
    subprotocol = next((p for p in offered if p.startswith("viser-v")), None)
    await ws.accept(subprotocol=subprotocol)
    session.connections += 1
    try:
        async with websockets.asyncio.client.connect(
            f"ws://127.0.0.1:{session.port}/",
            subprotocols=[subprotocol] if subprotocol else None,
            additional_headers={RELAY_KEY_HEADER: session.relay_key},
            max_size=None,
            compression=None,
            open_timeout=10,
        ) as upstream:

            async def browser_to_viser() -> None:
                while True:
                    message = await ws.receive()
                    if message["type"] == "websocket.disconnect":
                        return
                    if message.get("bytes") is not None:
                        await upstream.send(message["bytes"])
                    elif message.get("text") is not None:
                        await upstream.send(message["text"])

            async def viser_to_browser() -> None:
                async for message in upstream:
                    if isinstance(message, bytes):
                        await ws.send_bytes(message)
                    else:
                        await ws.send_text(message)

            await until_first_returns(browser_to_viser(), viser_to_browser())
    except (OSError, websockets.exceptions.WebSocketException, WebSocketDisconnect):
        pass
    finally:
        session.connections -= 1
        session.touch()
        if ws.client_state == WebSocketState.CONNECTED:
            with contextlib.suppress(RuntimeError):
                await ws.close()
