"""Boards of the fleet: list them, read one, edit its name and notes."""

from __future__ import annotations

from backend.errors import Invalid, NotFound
from backend.permissions import Actor, Resource
from backend.usecases.calibration_history import summary_status
from backend.usecases.context import App
from backend.usecases.trips import reevaluate_board


def list_boards(app: App, actor: Actor) -> list[dict]:
    """Every board with its last dump, calibration version and counts."""
    app.permissions.require(actor, "board.read", Resource("board"))
    rows = app.store.boards.summaries(fleet_ids=app.permissions.fleets(actor, "board.read"))
    return [{**r, "calibration_status": summary_status(app, r)} for r in rows]


def get_board(app: App, actor: Actor, serial: int) -> dict:
    app.permissions.require(actor, "board.read", Resource("board", serial))
    rows = app.store.boards.summaries(serial)
    if not rows:
        raise NotFound(f"no board with serial {serial}")
    return {**rows[0], "calibration_status": summary_status(app, rows[0])}


def edit_board(
    app: App,
    actor: Actor,
    serial: int,
    *,
    name: str | None = None,
    notes: str | None = None,
    measures_airspeed: bool | None = None,
    transport_profile: str | None = None,
    create: bool = False,
) -> dict:
    """Rename a board, change its notes, or say whether it has a pitot (`measures_airspeed`:
    without one its airspeed is not shown); `create`: a board not seen yet is added first (the
    demo names its boards before their first dump); `transport_profile`: its event profile
    (a transport.profiles name, "" for the default), its stored trips judged again."""
    app.permissions.require(actor, "board.edit", Resource("board", serial))
    if create:
        app.store.boards.get_or_create(serial, app.permissions.home_fleet(actor, "board.edit"))
    if transport_profile:
        from transport import ProfileError, get_profile

        try:
            get_profile(transport_profile)
        except ProfileError as exc:
            raise Invalid(str(exc), code="unknown_profile") from None
    with app.store.transaction():
        before = app.store.boards.get(serial)
        app.store.boards.update(
            serial,
            name=name,
            notes=notes,
            measures_airspeed=measures_airspeed,
            transport_profile=transport_profile,
        )
        if transport_profile is not None and (transport_profile or None) != before["transport_profile"]:
            reevaluate_board(app, actor, serial)
    return get_board(app, actor, serial)
