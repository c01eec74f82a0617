"""A live session stored as a recording like any other: begun when the first record is
kept, grown chunk by chunk, its gaps stored while it grows, closed with its damage report.
The live recorder (backend/live/recorder.py) calls these from its own thread."""

from __future__ import annotations

import logging
from collections.abc import Mapping

from backend.errors import storage_full
from backend.permissions import Actor, Resource
from backend.store.samples import STORED_COLUMNS  # noqa: F401  (the recorder's columns: fused rows and record flags)
from backend.usecases import trips
from backend.usecases.context import App

log = logging.getLogger("mrec.live")


def begin_live_recording(
    app: App, actor: Actor, *, board_serial: int, rate_hz: float, start_tick: int, start_utc_ms: int | None
) -> int:
    """A new live recording of the board, growing until it is finished: its id."""
    app.permissions.require(actor, "recording.record", Resource("board", board_serial))
    return app.store.recordings.create_live(
        int(board_serial),
        float(rate_hz),
        trigger="MANUAL",
        start_utc_ms=start_utc_ms,
        start_tick=int(start_tick),
        fleet_id=app.permissions.home_fleet(actor, "recording.record"),
    )


def growing_live_recordings(app: App, actor: Actor, board_serial: int) -> list[dict]:
    """The board's live recordings not yet finished (one being filled, or left by a crash)."""
    app.permissions.require(actor, "recording.read", Resource("board", board_serial))
    return app.store.recordings.list(board_serial=board_serial, source="live", status="recording", limit=10_000)


def append_live_samples(app: App, actor: Actor, recording_id: int, columns: Mapping[str, object]) -> int:
    app.permissions.require(actor, "recording.record", Resource("recording", recording_id))
    return app.store.recordings.append_samples(recording_id, columns)


def store_live_damage(app: App, actor: Actor, recording_id: int, damage: dict) -> bool:
    """The damage report so far (its gaps), stored while the recording grows so that a crash
    keeps them; False when the recording is closed already."""
    app.permissions.require(actor, "recording.record", Resource("recording", recording_id))
    return app.store.recordings.update_live_damage(recording_id, damage)


def finish_live_recording(app: App, actor: Actor, recording_id: int, damage: dict) -> dict:
    """Close the recording with its damage report, then detect its events (its own one-segment
    trip, usecases/trips.py). A detection that fails is logged; the recording is kept as it is."""
    app.permissions.require(actor, "recording.record", Resource("recording", recording_id))
    rec = app.store.recordings.finish_live(recording_id, damage)
    try:
        trips.detect_live_trip(app, actor, recording_id)
    except Exception as exc:  # the recording is kept whatever the detector makes of it
        if storage_full(exc):
            raise
        log.warning("live recording %s: no events detected: %s", recording_id, exc)
    return rec
