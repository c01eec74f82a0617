"""A board's calibrations: install a new version (validated, versioned, and the board's dumps
reprocessed with it), read the history and the current one, and the one fusion uses.

Installing is the same whether it comes from `PUT /api/boards/{serial}/calibration`,
`mrec calibrate --install` or the demo.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from backend.errors import Invalid, NotFound
from backend.permissions import Actor, Resource
from backend.usecases import accounts
from backend.usecases.context import App


def _parse(calibration: Any):
    from fusion.calibration import Calibration, CalibrationError

    if isinstance(calibration, Calibration):
        return calibration
    text = calibration if isinstance(calibration, (str, bytes)) else json.dumps(calibration)
    try:
        return Calibration.from_json(text)
    except (CalibrationError, ValueError, TypeError, KeyError, OverflowError) as exc:  # an integer beyond float64
        raise Invalid(f"not a valid calibration: {exc}", code="bad_calibration") from None


def install_calibration(
    app: App,
    actor: Actor,
    serial: int,
    calibration: Any,
    *,
    note: str = "",
    reprocess: bool = True,
    create_board: bool = False,
) -> tuple[dict, list[int]]:
    """Store a new calibration version for the board and make it current; with `reprocess`,
    queue every dump of the board for fusion with it. One unit of work.

    `calibration`: a fusion.calibration.Calibration, or its JSON (text or decoded). It is
    checked, and stamped with the board's serial and the new version number. A board not
    in the store is NotFound unless `create_board` (a board calibrated before its first dump).
    Returns (the calibration row, the ids of the jobs queued).
    """
    app.permissions.require(actor, "board.calibrate", Resource("board", serial))
    if not create_board:
        app.store.boards.get(serial)  # an unknown board is NotFound before its calibration is read
    cal = _parse(calibration)
    if cal.board_serial is not None and cal.board_serial != serial:
        raise Invalid(f"this calibration is for board {cal.board_serial}, not {serial}", code="wrong_board")
    store = app.store
    with store.transaction():
        board = (
            store.boards.get_or_create(serial, app.permissions.home_fleet(actor, "board.calibrate"))
            if create_board
            else store.boards.get(serial)
        )
        row = store.boards.put_calibration(
            board["id"],
            lambda version: dataclasses.replace(cal, board_serial=serial, version=version).to_json(),
            note=note,
        )
        job_ids = (
            [store.jobs.enqueue(d, reason="calibration")["id"] for d in store.dumps.ids_of_board(board["id"])]
            if reprocess
            else []
        )
        accounts.record(
            app, actor, "board.calibrate", fleet_id=board["fleet_id"], target=f"board {serial}", version=row["version"]
        )
    return row, job_ids


def list_calibrations(app: App, actor: Actor, serial: int) -> list[dict]:
    app.permissions.require(actor, "board.read", Resource("board", serial))
    return app.store.boards.calibrations(app.store.boards.get(serial)["id"])


def current_calibration(app: App, actor: Actor, serial: int) -> dict:
    app.permissions.require(actor, "board.read", Resource("board", serial))
    row = app.store.boards.current_calibration(app.store.boards.get(serial)["id"])
    if row is None:
        raise NotFound(f"board {serial} has no calibration yet (nominal datasheet values are used)")
    return row


def calibration_for_fusion(app: App, actor: Actor, serial: int):
    """(Calibration, calibration id) current for the board, the datasheet figures and None
    if it has none; a board seen for the first time (a live connection) is added."""
    from fusion.calibration import Calibration

    app.permissions.require(actor, "board.read", Resource("board", serial))
    with app.store.transaction():
        board = app.store.boards.get_or_create(int(serial), app.permissions.home_fleet(actor, "live.control"))
    row = app.store.boards.current_calibration(board["id"])
    if row is None:
        return Calibration.identity(int(serial)), None
    return Calibration.from_json(row["calibration"]), int(row["id"])
