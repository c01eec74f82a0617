"""Boards of the fleet: list them, read one, edit its name and notes."""

from __future__ import annotations

from backend.errors import NotFound
from backend.permissions import Actor, Resource
from backend.usecases.context import App


def list_boards(app: App, actor: Actor) -> list[dict]:
    """Every board with its last dump, calibration version and counts."""
    app.permissions.require(actor, "board.read", Resource("board"))
    return app.store.boards.summaries(fleet_ids=app.permissions.fleets(actor, "board.read"))


def get_board(app: App, actor: Actor, serial: int) -> dict:
    app.permissions.require(actor, "board.read", Resource("board", serial))
    rows = app.store.boards.summaries(serial)
    if not rows:
        raise NotFound(f"no board with serial {serial}")
    return rows[0]


def edit_board(
    app: App,
    actor: Actor,
    serial: int,
    *,
    name: str | None = None,
    notes: str | None = None,
    measures_airspeed: bool | None = None,
    create: bool = False,
) -> dict:
    """Rename a board, change its notes, or say whether it has a pitot (`measures_airspeed`:
    without one its airspeed is not shown); `create`: a board not seen yet is added first (the
    demo names its boards before their first dump)."""
    app.permissions.require(actor, "board.edit", Resource("board", serial))
    if create:
        app.store.boards.get_or_create(serial, app.permissions.home_fleet(actor, "board.edit"))
    app.store.boards.update(serial, name=name, notes=notes, measures_airspeed=measures_airspeed)
    return get_board(app, actor, serial)
