"""Boards and their versioned calibrations (SQLite)."""

from __future__ import annotations

import json
from collections.abc import Callable, Collection, Iterable

from backend.errors import NotFound
from backend.store.db import Repository, in_fleets, utc_now_iso

_SUMMARY = """
    SELECT b.*, (SELECT f.name FROM fleets f WHERE f.id = b.fleet_id) AS fleet,
           c.version AS calibration_version, c.created_at AS calibrated_at,
           (SELECT f.calibration_interval_days FROM fleets f WHERE f.id = b.fleet_id) AS fleet_calibration_interval_days,
           (SELECT COUNT(*) FROM recordings r WHERE r.board_id = b.id) AS n_recordings,
           (SELECT COUNT(*) FROM dumps d WHERE d.board_id = b.id) AS n_dumps,
           (SELECT MAX(d.received_at) FROM dumps d WHERE d.board_id = b.id) AS last_dump_at,
           (SELECT d.id FROM dumps d WHERE d.board_id = b.id ORDER BY d.received_at DESC, d.id DESC LIMIT 1)
               AS last_dump_id,
           (SELECT MAX(r.end_utc_ms) FROM recordings r WHERE r.board_id = b.id) AS last_recorded_utc_ms,
           (SELECT COALESCE(SUM(t.n_high), 0) FROM trips t WHERE t.board_id = b.id) AS events_high,
           (SELECT COALESCE(SUM(t.n_medium), 0) FROM trips t WHERE t.board_id = b.id) AS events_medium,
           (SELECT COALESCE(SUM(t.n_low), 0) FROM trips t WHERE t.board_id = b.id) AS events_low,
           (SELECT COALESCE(SUM(t.n_excursions), 0) FROM trips t WHERE t.board_id = b.id) AS events_excursions,
           (SELECT COUNT(*) FROM events e JOIN trips t ON t.id = e.trip_id
             WHERE t.board_id = b.id AND e.reviewed = 0) AS events_unreviewed,
           (SELECT COUNT(*) FROM trips t WHERE t.board_id = b.id AND t.verdict = 'fail') AS trips_failed
    FROM boards b LEFT JOIN calibrations c ON c.id = b.calibration_id
"""


class SqliteBoards(Repository):
    def get_or_create(self, serial: int, fleet_id: int | None = None) -> dict:
        """The board with this serial, created on first sight (a dump or a live connection) in
        `fleet_id` (the uploader's; fleet 1 when None). A board that exists keeps its fleet."""
        now = utc_now_iso()
        self._db.execute(
            "INSERT INTO boards (serial, name, created_at, last_seen_at, fleet_id) VALUES (?, ?, ?, ?, ?) "
            "ON CONFLICT(serial) DO UPDATE SET last_seen_at = excluded.last_seen_at",
            [int(serial), f"board {int(serial)}", now, now, 1 if fleet_id is None else int(fleet_id)],
        )
        return self.get(serial)

    def get(self, serial: int) -> dict:
        row = next(self._db.query("SELECT * FROM boards WHERE serial = ?", [int(serial)]), None)
        if row is None:
            raise NotFound(f"no board with serial {serial}")
        return row

    def ids_by_serial(self, serials: Iterable[int]) -> dict[int, int]:
        """{serial: board id} of the boards that exist among `serials`."""
        serials = sorted({int(s) for s in serials})
        if not serials:
            return {}
        marks = ", ".join("?" for _ in serials)
        return {
            r["serial"]: r["id"]
            for r in self._db.query(f"SELECT id, serial FROM boards WHERE serial IN ({marks})", serials)
        }

    def summaries(self, serial: int | None = None, fleet_ids: Collection[int] | None = None) -> list[dict]:
        """Every board (or the one with `serial`; with `fleet_ids`, of those fleets only) with
        what the fleet view shows: last dump, calibration version, counts."""
        where, params = in_fleets("b.fleet_id", fleet_ids)
        if serial is None:
            return list(self._db.query(f"{_SUMMARY} WHERE {where} ORDER BY b.serial", params))
        return list(self._db.query(f"{_SUMMARY} WHERE b.serial = ? AND {where}", [int(serial), *params]))

    def update(
        self,
        serial: int,
        name: str | None = None,
        notes: str | None = None,
        measures_airspeed: bool | None = None,
        transport_profile: str | None = None,
    ) -> dict:
        """Only the fields given change; `transport_profile` "" clears it (the default again)."""
        with self._connections.transaction() as db:
            board = self.get(serial)
            if name is not None:
                db.execute("UPDATE boards SET name = ? WHERE id = ?", [name, board["id"]])
            if notes is not None:
                db.execute("UPDATE boards SET notes = ? WHERE id = ?", [notes, board["id"]])
            if measures_airspeed is not None:
                db.execute(
                    "UPDATE boards SET measures_airspeed = ? WHERE id = ?", [int(measures_airspeed), board["id"]]
                )
            if transport_profile is not None:
                db.execute(
                    "UPDATE boards SET transport_profile = ? WHERE id = ?", [transport_profile or None, board["id"]]
                )
        return self.get(serial)

    # --- calibrations ---------------------------------------------------------------

    def put_calibration(self, board_id: int, calibration_json: str | Callable[[int], str], note: str = "") -> dict:
        """A new calibration version for the board, made current. Older versions are kept.

        `calibration_json` may be a function of the new version number, so the stored
        document carries the same version as its row.
        """
        with self._connections.transaction() as db:
            version = db.execute(
                "SELECT COALESCE(MAX(version), 0) + 1 FROM calibrations WHERE board_id = ?", [board_id]
            ).fetchone()[0]
            if callable(calibration_json):
                calibration_json = calibration_json(version)
            json.loads(calibration_json)
            cal_id = db.execute(
                "INSERT INTO calibrations (board_id, version, calibration, note, created_at) VALUES (?, ?, ?, ?, ?)",
                [board_id, version, calibration_json, note, utc_now_iso()],
            ).lastrowid
            db.execute("UPDATE boards SET calibration_id = ? WHERE id = ?", [cal_id, board_id])
        return self.get_calibration(cal_id)

    def get_calibration(self, calibration_id: int) -> dict:
        row = next(self._db.query("SELECT * FROM calibrations WHERE id = ?", [calibration_id]), None)
        if row is None:
            raise NotFound(f"no calibration {calibration_id}")
        return row

    def current_calibration(self, board_id: int) -> dict | None:
        return next(
            self._db.query(
                "SELECT c.* FROM calibrations c JOIN boards b ON b.calibration_id = c.id WHERE b.id = ?", [board_id]
            ),
            None,
        )

    def calibrations(self, board_id: int) -> list[dict]:
        return list(self._db.query("SELECT * FROM calibrations WHERE board_id = ? ORDER BY version", [board_id]))
