"""One viser server per open 3D view, so two tabs never move each other's model.

viser's `server.scene` goes to every browser connected to that server; a recording page
owns its cursor, so each page gets a session: a token, a viser server on 127.0.0.1 with a
free port, and the scene built on it. The browser never talks to that port: it reaches it
through the backend's relay (backend/api/viewer.py), one origin and one port, behind the
app's Host and Origin checks (and its sign-in, once there is one). The viser server itself
refuses every request, page or WebSocket, that lacks its session's relay key (a secret header
only the relay sends): a page on another origin, or another user of this machine, cannot
open the port directly and watch a recording.
A server costs about 15 ms and one thread; idle sessions are closed after a while.
"""

from __future__ import annotations

import atexit
import contextlib
import hmac
import http
import io
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import viser

IDLE_CLOSE_S = 15 * 60.0  # a session nobody is connected to is closed after this
MAX_SESSIONS = 32


RELAY_KEY_HEADER = "X-Mrec-Relay-Key"  # the relay sends it; the viser server refuses requests without it
_STARTING = threading.Lock()  # one viser server starts at a time: the key hook below is process-wide


@contextlib.contextmanager
def _relay_key_required(key: str):
    """While a viser server starts, its WebSocket server (websockets' `serve`, which viser 1.1.1
    calls in its own thread before ViserServer() returns) gets a `process_request` that answers
    403 to any request without `key` in RELAY_KEY_HEADER, then hands over to viser's own (which
    serves its page over HTTP). viser has no option for this, so the hook wraps the call.
    Yields a list that holds True once the hook was used: a viser that starts its server some
    other way is refused (fails closed) rather than served without the check."""
    import websockets.asyncio.server as ws_server

    original = ws_server.serve
    expected = key.encode()
    used: list[bool] = []

    def serve(handler, *args, process_request=None, **kwargs):
        used.append(True)

        def relay_only(connection, request):
            offered = request.headers.get(RELAY_KEY_HEADER, "").encode("utf-8", "replace")
            if not hmac.compare_digest(offered, expected):
                return connection.respond(http.HTTPStatus.FORBIDDEN, "open the 3D view through the mrec dashboard\n")
            return process_request(connection, request) if process_request is not None else None

        return original(handler, *args, process_request=relay_only, **kwargs)

    ws_server.serve = serve
    try:
        yield used
    finally:
        ws_server.serve = original


def start_viser_server() -> tuple[viser.ViserServer, str]:
    """A quiet viser server on a free 127.0.0.1 port that answers only requests carrying its
    relay key (returned beside it), with the Share button hidden (it calls an outside service)
    and no control panel (the page has its own controls).
    The default lights cast no shadows: nothing in the recording or live scenes receives
    one (the ground grid has no shadow), and the shadow maps were three extra render passes
    per frame, costly with software WebGL."""
    import viser

    key = secrets.token_urlsafe(24)
    with _STARTING, _relay_key_required(key) as hooked, contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    if not hooked:
        _stop_quietly(server)
        raise RuntimeError(f"viser {viser.__version__} started its server without the relay key check")
    server.gui.configure_theme(show_share_button=False, show_logo=False, control_width="small")
    server.gui.main_panel.minimize()
    # and again for each browser as it connects, as a command of its own: at load 9 a client once
    # kept the panel open over the 3D view for a minute (the server-wide minimise replayed to it)
    server.on_client_connect(_minimise_panel)
    server.scene.configure_default_lights(enabled=True, cast_shadow=False)
    return server, key


def _minimise_panel(client) -> None:
    client.gui.main_panel.minimize()


@dataclass
class ViewerSession:
    token: str
    key: str  # what is shown, e.g. "recording:12" or "live:/dev/ttyUSB0"
    server: viser.ViserServer
    scene: Any  # RecordingScene, or whatever the builder returned (the live view's scene)
    relay_key: str = field(default="", repr=False)  # what the relay sends its viser server (RELAY_KEY_HEADER)
    owner: tuple[str, int | str] | None = None  # what it shows, for the permission check: ("recording", 12)
    created: float = field(default_factory=time.monotonic)
    last_used: float = field(default_factory=time.monotonic)
    connections: int = 0

    @property
    def port(self) -> int:
        return self.server.get_port()

    def touch(self) -> None:
        self.last_used = time.monotonic()


class ViewerHub:
    """Creates, finds and closes viewer sessions (thread-safe)."""

    def __init__(self, *, idle_close_s: float = IDLE_CLOSE_S, max_sessions: int = MAX_SESSIONS):
        self.idle_close_s = idle_close_s
        self.max_sessions = max_sessions
        self._sessions: dict[str, ViewerSession] = {}
        self._lock = threading.Lock()
        atexit.register(self.close_all)

    def create(
        self, key: str, build: Callable[[viser.ViserServer], Any], owner: tuple[str, int | str] | None = None
    ) -> ViewerSession:
        """Start a viser server, let `build(server)` fill its scene, and register the session;
        `owner` is what it shows (a recording or a live session), whose fleet the view is in."""
        self.close_idle()
        server, relay_key = start_viser_server()
        try:
            scene = build(server)
        except BaseException:
            _stop_quietly(server)
            raise
        session = ViewerSession(
            token=secrets.token_urlsafe(12), key=key, server=server, scene=scene, relay_key=relay_key, owner=owner
        )
        with self._lock:
            self._sessions[session.token] = session
        self._enforce_limit()
        return session

    def get(self, token: str, *, touch: bool = True) -> ViewerSession:
        with self._lock:
            session = self._sessions[token]
        if touch:
            session.touch()
        return session

    def sessions(self) -> list[ViewerSession]:
        with self._lock:
            return list(self._sessions.values())

    def close(self, token: str) -> bool:
        with self._lock:
            session = self._sessions.pop(token, None)
        if session is None:
            return False
        _stop_quietly(session.server)
        return True

    def close_idle(self) -> None:
        now = time.monotonic()
        for s in self.sessions():
            if s.connections == 0 and now - s.last_used > self.idle_close_s:
                self.close(s.token)

    def close_all(self) -> None:
        for s in self.sessions():
            self.close(s.token)

    def _enforce_limit(self) -> None:
        live = sorted(self.sessions(), key=lambda s: (s.connections > 0, s.last_used))
        for s in live[: max(0, len(live) - self.max_sessions)]:
            self.close(s.token)


def _stop_quietly(server: viser.ViserServer) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()
