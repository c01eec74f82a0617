"""Live boards over their serial ports: list the ports, open and close a session on one,
start and stop its stream, download its flash, watch the messages it sends."""

from __future__ import annotations

from typing import Any

from backend.errors import Conflict, Forbidden, NotFound
from backend.permissions import Actor, Resource
from backend.usecases.context import App

DEFAULT_FLEET_ID = 1  # a session opened by the command line or the service, until its board is known


def list_ports(app: App, actor: Actor) -> list[dict]:
    """Detected ports (serial.tools.list_ports), emulated and configured ones, and any port
    typed by hand while it is connected; each with the session on it, if any. A port another
    fleet's session holds is only "in use": no session id, no board."""
    from ingest.ports import list_serial_ports

    app.permissions.require(actor, "live.read", Resource("serial_port"))
    manager = app.live
    out: list[dict] = []
    for p in list_serial_ports(tuple(app.settings.serial_ports)):
        session = manager.by_port(p.device)
        mine = session is not None and _visible(app, actor, "live.read", session.id)
        out.append(
            {
                "port": p.device,
                "description": p.description or "",
                "hwid": p.hwid or "",
                "source": p.source,
                "available": p.available,
                "in_use": session is not None,
                "session_id": session.id if mine else None,
            }
        )
    known = {p["port"] for p in out}
    for s in manager.sessions():
        if s.port not in known and _visible(app, actor, "live.read", s.id):
            out.append(
                {
                    "port": s.port,
                    "description": "typed in",
                    "hwid": "",
                    "source": "typed",
                    "available": True,
                    "in_use": True,
                    "session_id": s.id,
                }
            )
    return out


def list_sessions(app: App, actor: Actor) -> list[Any]:
    """The status (backend.live.messages.LiveStatus) of every live session of the actor's fleets."""
    app.permissions.require(actor, "live.read", Resource("live_session"))
    return [s.status() for s in app.live.sessions() if _visible(app, actor, "live.read", s.id)]


def get_session(app: App, actor: Actor, session_id: str) -> Any:
    app.permissions.require(actor, "live.read", Resource("live_session", session_id))
    return app.live.get(session_id)


def connect_board(app: App, actor: Actor, port: str) -> tuple[Any, bool]:
    """Open the port and identify the board: (session, created); a port connected already
    gives its session back (409 if it is another fleet's). Only a port the system lists or the
    administrator configured is opened; any other name is refused before the file system is
    touched, with the same words whether or not it exists. A board that says it is in a fleet
    where the actor may not run live sessions is let go again (403). Talks to the port: call it
    off the event loop."""
    from ingest.ports import allowed_ports

    app.permissions.require(actor, "live.control", Resource("serial_port", port))
    port = port.strip()
    if port not in allowed_ports(app.settings.serial_ports):
        raise Forbidden(
            "not an allowed port: connect one of the ports this server lists, or ask its administrator to "
            "configure it (mrec serve --serial-port PORT)",
            code="port_not_allowed",
        )
    existing = app.live.by_port(port)
    if existing is not None:
        if not _visible(app, actor, "live.read", existing.id):
            raise Conflict("this port is in use by another live session", code="port_in_use")
        app.permissions.require(actor, "live.control", Resource("live_session", existing.id))
    fleet_id = app.permissions.home_fleet(actor, "live.control") or DEFAULT_FLEET_ID
    session, created = app.live.connect(port, actor=actor, fleet_id=fleet_id)
    if created and not _visible(app, actor, "live.control", session.id):
        app.live.disconnect(session.id)
        raise Forbidden(
            "the board on this port belongs to a fleet where you may not run live sessions", code="board_not_yours"
        )
    return session, created


def disconnect_board(app: App, actor: Actor, session_id: str) -> None:
    """Stop the stream (closing its recording), close the port."""
    app.permissions.require(actor, "live.control", Resource("live_session", session_id))
    app.live.disconnect(session_id)


def _not_while_calibrating(session: Any, what: str) -> None:
    """The calibration wizard's session is the stream's recording: ending or restarting it
    would cut the session short, so it is refused until the wizard is cancelled or done."""
    if session.calibrating:
        raise Conflict(
            f"a calibration session owns the stream: cancel the calibration before you {what}", code="wizard_running"
        )


def start_stream(app: App, actor: Actor, session_id: str, rate_hz: float) -> Any:
    """Stream at rate_hz (a new recording); the session's status."""
    app.permissions.require(actor, "live.control", Resource("live_session", session_id))
    session = app.live.get(session_id)
    _not_while_calibrating(session, "start a new stream")
    session.start_stream(rate_hz, actor=actor)
    return session.status()


def stop_stream(app: App, actor: Actor, session_id: str) -> Any:
    app.permissions.require(actor, "live.control", Resource("live_session", session_id))
    session = app.live.get(session_id)
    _not_while_calibrating(session, "stop the stream")
    session.stop_stream()
    return session.status()


def start_flash_download(app: App, actor: Actor, session_id: str) -> Any:
    """Read the board's chip in the background (backend/usecases/flash.py); pressed again
    after a failure, it resumes where it stopped. The session's status."""
    app.permissions.require(actor, "board.download_flash", Resource("live_session", session_id))
    session = app.live.get(session_id)
    _not_while_calibrating(session, "read the chip")
    session.start_flash_download(actor=actor)  # the download asks again, for the board it finds
    return session.status()


def flash_progress(app: App, actor: Actor, session_id: str) -> dict:
    app.permissions.require(actor, "live.read", Resource("live_session", session_id))
    session = app.live.get(session_id)
    if session.flash is None:
        raise NotFound("no flash download has been started for this board")
    return session.flash.as_dict()


def watch(app: App, actor: Actor, topic: str = "*") -> tuple[Any, list[Any]]:
    """Subscribe to a session's messages ("*": every session the actor may read): (the
    subscription, the sessions watched, whose status and last minute of rows go first). Each
    message is checked against the actor's fleets as it is sent. Call on the event loop the
    messages are read on; `app.live.hub.unsubscribe` at the end."""
    app.permissions.require(actor, "live.read", Resource("live_session", None if topic == "*" else topic))
    if topic != "*":
        app.live.get(topic)  # an unknown session is 404, as for another fleet's

    def may_see(session_id: str) -> bool:
        return _visible(app, actor, "live.read", session_id)

    sub = app.live.hub.subscribe(topic, may_see=may_see)
    return sub, [s for s in app.live.sessions() if topic in ("*", s.id) and may_see(s.id)]


def _visible(app: App, actor: Actor, action: str, session_id: str) -> bool:
    """May the actor do `action` to this session? (one that is gone: no)"""
    if app.live.fleet_of(session_id) is None:
        return False
    return app.permissions.allowed(actor, action, Resource("live_session", session_id))
