"""What a live session needs from the rest of the backend, in one place: the use cases
(the board's calibration, the recording, the flash download), the streaming filter and the
3D view of the application's viewer hub.

Kept apart from the session logic so that the session is the same whether it runs in
the API server or in a benchmark, and so that each dependency is named once.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import TYPE_CHECKING, Any

from backend.usecases import calibrations, flash

if TYPE_CHECKING:
    from backend.live.recorder import LiveRecorder
    from backend.live.scene import LiveScene
    from backend.live.session import LiveSession
    from fusion.stream import LiveFuser

log = logging.getLogger(__name__)


class LiveServices:
    def __init__(self, app: Any, *, viewer: bool = True):
        self.app = app  # backend.application.Application: settings, store, permissions, viewer hub
        self.viewer_enabled = viewer
        self._views: dict[str, Any] = {}  # session id -> ViewerSession
        self._lock = threading.Lock()

    def board_fleet(self, serial: int) -> int | None:
        """The fleet of a board the store knows (None: never seen)."""
        return self.app.store.accounts.fleet_of("board", serial)

    def make_fuser(self, session: LiveSession, rate_hz: float) -> LiveFuser:
        from fusion.stream import LiveFuser

        serial = int(session.board["serial"])
        calibration, calibration_id = calibrations.calibration_for_fusion(self.app, session.actor, serial)
        return LiveFuser(
            board_serial=serial,
            rate_hz=rate_hz,
            calibration=calibration,
            calibration_id=calibration_id,
            start_utc_ms=int(time.time() * 1000),
            p_ref_pa=session.altitude_ref_pa,
        )

    def recorder(self, session: LiveSession, **kwargs) -> LiveRecorder:
        """The recorder of one streaming run, writing as the actor who started it."""
        from backend.live.recorder import LiveRecorder

        return LiveRecorder(self.app, session.actor, **kwargs)

    def download_flash(self, session: LiveSession, *, progress, resume):
        """The board's whole chip into the store (backend/usecases/flash.py)."""
        return flash.download_board_flash(
            self.app,
            session.actor,
            session.link,
            board_serial=session.board.get("serial", "unknown"),
            progress=progress,
            resume=resume,
        )

    # ----- 3D view ---------------------------------------------------------------------

    def _viewer_hub(self):
        if not self.viewer_enabled:
            return None
        return self.app.viewer_hub

    def _view(self, session: LiveSession):
        hub = self._viewer_hub()
        if hub is None:
            return None
        with self._lock:
            view = self._views.get(session.id)
            if view is not None:
                try:
                    hub.get(view.token)  # closed by the hub when idle? then make a new one
                    return view
                except KeyError:
                    self._views.pop(session.id, None)
            title = f"board {session.board.get('serial', '?')}"
            try:
                from backend.live.scene import LiveScene

                view = hub.create(
                    f"live:{session.port}", lambda server: LiveScene(server, title), owner=("live_session", session.id)
                )
            except Exception:
                log.exception("live 3D view for %s could not start", session.port)
                return None
            view.scene.watched = lambda: view.connections > 0
            self._views[session.id] = view
            return view

    def live_scene(self, session: LiveSession) -> LiveScene | None:
        """The session's 3D scene, its track cleared for a new streaming run."""
        view = self._view(session)
        if view is None:
            return None
        view.touch()
        view.scene.reset()
        return view.scene

    def viewer_info(self, session: LiveSession) -> dict | None:
        view = self._view(session) if session.state != "closed" else None
        if view is None:
            return None
        return {"token": view.token, "client_path": "/viewer/", "ws_path": f"/viewer/ws/{view.token}"}

    def forget(self, session: LiveSession) -> None:
        with self._lock:
            view = self._views.pop(session.id, None)
        hub = self._viewer_hub()
        if view is not None and hub is not None:
            hub.close(view.token)
