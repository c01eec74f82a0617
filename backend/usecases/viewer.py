"""3D views of a recording: open one (a viser server of the application's viewer hub with
the recording's track), move its cursor, close it, and find it for a WebSocket."""

from __future__ import annotations

from typing import Any

from backend.errors import Invalid, NotFound
from backend.permissions import Actor, Resource
from backend.usecases.context import App

TRACK_FIELDS = ("east_m", "north_m", "up_m", "speed_mps", "roll_deg", "pitch_deg", "heading_deg")


def open_recording_view(app: App, actor: Actor, recording_id: int) -> Any:
    """A new view (backend.viewer.ViewerSession) of the recording at full resolution."""
    from backend.usecases.trips import recording_stops
    from backend.viewer.scene import RecordingScene, Track, hold_at_rest

    app.permissions.require(actor, "viewer.open", Resource("recording", recording_id))
    app.store.recordings.get(recording_id)
    series = app.store.recordings.read_series(recording_id, (*TRACK_FIELDS, "lat_deg", "lon_deg"))
    if len(series["t_s"]) == 0:
        raise NotFound(f"recording {recording_id} has no samples yet")
    # at rest the track is the stop's one averaged position, not the GPS noise (issue 15 item 15)
    stops = recording_stops(app, actor, recording_id)
    positions, rings = hold_at_rest(series, stops)
    columns = {name: series[name] for name in TRACK_FIELDS} | positions
    track = Track(t_s=series["t_s"], **columns, rest_rings=rings, title=f"recording {recording_id}")
    return app.viewer_hub.create(
        f"recording:{recording_id}", lambda server: RecordingScene(server, track), owner=("recording", recording_id)
    )


def get_view(app: App, actor: Actor, token: str) -> Any:
    """The open view with this token (its viser server, scene and connection count)."""
    app.permissions.require(actor, "viewer.open", Resource("viewer", token))
    try:
        return app.viewer_hub.get(token)
    except KeyError:
        raise NotFound(f"no viewer session {token!r} (closed after being idle?)") from None


def move_cursor(app: App, actor: Actor, token: str, t_s: float, follow: bool | None = None, focus: bool = False):
    """Pose the model at t_s of the recording: (the time shown, position east/north/up, wxyz);
    `focus`: the cameras come close to it (an event's replay)."""
    view = get_view(app, actor, token)
    position, wxyz = view.scene.set_time(t_s, follow, focus)
    return view.scene.t_s, position, wxyz


def highlight_face(app: App, actor: Actor, token: str, face: str | None) -> str | None:
    """Show the face an event struck on the view's model (None clears); Invalid for a name that
    is not a face of the box."""
    view = get_view(app, actor, token)
    try:
        return view.scene.highlight_face(face)
    except ValueError as exc:
        raise Invalid(str(exc), code="unknown_face") from None


def close_view(app: App, actor: Actor, token: str) -> None:
    app.permissions.require(actor, "viewer.open", Resource("viewer", token))
    app.viewer_hub.close(token)
