"""Live boards over their serial ports: list the ports, open and close a session on one,
start and stop its stream, download its flash, watch the messages it sends."""

from __future__ import annotations

from typing import Any

from backend.errors import Forbidden, NotFound
from backend.permissions import Actor, Resource
from backend.usecases.context import App


def list_ports(app: App, actor: Actor) -> list[dict]:
    """Detected ports (serial.tools.list_ports), emulated and configured ones, and any port
    typed by hand while it is connected; each with the session on it, if any."""
    from ingest.ports import list_serial_ports

    app.permissions.require(actor, "live.read", Resource("serial_port"))
    manager = app.live
    out: list[dict] = []
    for p in list_serial_ports(tuple(app.settings.serial_ports)):
        session = manager.by_port(p.device)
        out.append(
            {
                "port": p.device,
                "description": p.description or "",
                "hwid": p.hwid or "",
                "source": p.source,
                "available": p.available,
                "session_id": session.id if session else None,
            }
        )
    known = {p["port"] for p in out}
    for s in manager.sessions():
        if s.port not in known:
            out.append(
                {
                    "port": s.port,
                    "description": "typed in",
                    "hwid": "",
                    "source": "typed",
                    "available": True,
                    "session_id": s.id,
                }
            )
    return out


def list_sessions(app: App, actor: Actor) -> list[Any]:
    """Every live session's status (backend.live.messages.LiveStatus)."""
    app.permissions.require(actor, "live.read", Resource("live_session"))
    return [s.status() for s in app.live.sessions()]


def get_session(app: App, actor: Actor, session_id: str) -> Any:
    app.permissions.require(actor, "live.read", Resource("live_session", session_id))
    return app.live.get(session_id)


def connect_board(app: App, actor: Actor, port: str) -> tuple[Any, bool]:
    """Open the port and identify the board: (session, created); a port connected already
    gives its session back. Only a port the system lists or the administrator configured is
    opened; any other name is refused before the file system is touched, with the same words
    whether or not it exists. Talks to the port: call it off the event loop."""
    from ingest.ports import allowed_ports

    app.permissions.require(actor, "live.control", Resource("serial_port", port))
    port = port.strip()
    if port not in allowed_ports(app.settings.serial_ports):
        raise Forbidden(
            "not an allowed port: connect one of the ports this server lists, or ask its administrator to "
            "configure it (mrec serve --serial-port PORT)",
            code="port_not_allowed",
        )
    return app.live.connect(port, actor=actor)


def disconnect_board(app: App, actor: Actor, session_id: str) -> None:
    """Stop the stream (closing its recording), close the port."""
    app.permissions.require(actor, "live.control", Resource("live_session", session_id))
    app.live.disconnect(session_id)


def start_stream(app: App, actor: Actor, session_id: str, rate_hz: float) -> Any:
    """Stream at rate_hz (a new recording); the session's status."""
    app.permissions.require(actor, "live.control", Resource("live_session", session_id))
    session = app.live.get(session_id)
    session.start_stream(rate_hz, actor=actor)
    return session.status()


def stop_stream(app: App, actor: Actor, session_id: str) -> Any:
    app.permissions.require(actor, "live.control", Resource("live_session", session_id))
    session = app.live.get(session_id)
    session.stop_stream()
    return session.status()


def start_flash_download(app: App, actor: Actor, session_id: str) -> Any:
    """Read the board's chip in the background (backend/usecases/flash.py); pressed again
    after a failure, it resumes where it stopped. The session's status."""
    app.permissions.require(actor, "board.download_flash", Resource("live_session", session_id))
    session = app.live.get(session_id)
    session.start_flash_download(actor=actor)  # the download asks again, for the board it finds
    return session.status()


def flash_progress(app: App, actor: Actor, session_id: str) -> dict:
    app.permissions.require(actor, "live.read", Resource("live_session", session_id))
    session = app.live.get(session_id)
    if session.flash is None:
        raise NotFound("no flash download has been started for this board")
    return session.flash.as_dict()


def watch(app: App, actor: Actor, topic: str = "*") -> tuple[Any, list[Any]]:
    """Subscribe to a session's messages ("*": every session's): (the subscription, the
    sessions watched, whose status and last minute of rows go first). Call on the event
    loop the messages are read on; `app.live.hub.unsubscribe` at the end."""
    app.permissions.require(actor, "live.read", Resource("live_session", None if topic == "*" else topic))
    sub = app.live.hub.subscribe(topic)
    return sub, [s for s in app.live.sessions() if topic in ("*", s.id)]
