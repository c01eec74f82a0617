"""Raw dumps (SQLite rows, files under the data directory): the bytes as received,
content-addressed by SHA-256, plus their rows; and the uploads that were not dumps.

The file is moved into dumps/ before its row is written, so a row never points at a
missing file; a crash in between leaves only an orphan file that the next upload of the
same bytes adopts. Files are made read-only and never rewritten.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Collection
from pathlib import Path

from backend.errors import Conflict, NotFound
from backend.settings import Settings
from backend.store.db import Connections, Repository, in_fleets, utc_now_iso
from backend.store.jobs import SqliteJobs

# A dump row as the use cases see it: its board's serial and its recordings' ids with it.
_SELECT = """
    SELECT d.*, b.serial AS board_serial, b.transport_profile AS board_transport_profile,
           (SELECT json_group_array(id) FROM (SELECT id FROM recordings r WHERE r.dump_id = d.id
                                              ORDER BY segment_index)) AS recording_ids,
           t.verdict AS trip_verdict, t.profile AS trip_profile, t.error AS trip_error,
           t.n_high AS events_high, t.n_medium AS events_medium, t.n_low AS events_low,
           t.n_excursions AS events_excursions,
           (SELECT COUNT(*) FROM events e WHERE e.trip_id = t.id AND e.reviewed = 0) AS events_unreviewed,
           t.id AS trip_id
    FROM dumps d LEFT JOIN boards b ON b.id = d.board_id LEFT JOIN trips t ON t.dump_id = d.id
"""


def content_path(root: Path, sha256: str) -> Path:
    return root / sha256[:2] / f"{sha256}.bin"


def adopt_file(tmp_path: Path, target: Path) -> None:
    """Move tmp_path to target unless identical content is already there."""
    target.parent.mkdir(parents=True, exist_ok=True)
    if target.exists():
        tmp_path.unlink(missing_ok=True)
        return
    os.chmod(tmp_path, 0o444)
    os.replace(tmp_path, target)


def _row(row: dict | None) -> dict | None:
    if row is not None:
        row["parse_report"] = json.loads(row["parse_report"])
        row["recording_ids"] = json.loads(row["recording_ids"])
    return row


class SqliteDumps(Repository):
    def __init__(self, connections: Connections, settings: Settings, jobs: SqliteJobs):
        super().__init__(connections)
        self._settings = settings
        self._jobs = jobs

    def find_by_sha(self, sha256: str) -> dict | None:
        return _row(next(self._db.query(_SELECT + " WHERE d.sha256 = ?", [sha256]), None))

    def get(self, dump_id: int) -> dict:
        row = _row(next(self._db.query(_SELECT + " WHERE d.id = ?", [dump_id]), None))
        if row is None:
            raise NotFound(f"no dump {dump_id}")
        return row

    def list(
        self,
        board_serial: int | None = None,
        limit: int = 1000,
        offset: int = 0,
        fleet_ids: Collection[int] | None = None,
    ) -> list[dict]:
        where, params = in_fleets("d.fleet_id", fleet_ids)
        if board_serial is not None:
            where, params = f"{where} AND b.serial = ?", [*params, int(board_serial)]
        sql = f"{_SELECT} WHERE {where} ORDER BY d.received_at DESC, d.id DESC LIMIT ? OFFSET ?"
        return [_row(r) for r in self._db.query(sql, [*params, limit, offset])]

    def ids_of_board(self, board_id: int) -> list[int]:
        return [r["id"] for r in self._db.query("SELECT id FROM dumps WHERE board_id = ? ORDER BY id", [board_id])]

    def set_status(self, dump_id: int, status: str) -> None:
        self._db.execute("UPDATE dumps SET status = ? WHERE id = ?", [status, dump_id])

    def set_profile(self, dump_id: int, transport_profile: str | None) -> None:
        """The dump's own event profile (None: its board's again)."""
        self._db.execute("UPDATE dumps SET transport_profile = ? WHERE id = ?", [transport_profile, dump_id])

    def raw_path(self, dump: dict) -> Path:
        return self._settings.data_dir / dump["path"]

    def store(
        self,
        tmp_path: Path,
        sha256: str,
        size_bytes: int,
        *,
        source: str,
        filename: str | None,
        board_id: int | None,
        parse_report: dict,
        reason: str = "upload",
        fleet_id: int = 1,
    ) -> tuple[dict, dict, bool]:
        """Keep the file and its row (in `fleet_id`: its board's, or the uploader's when it names
        no board) and queue its fusion job, all or nothing.

        Returns (dump, job, created). Same bytes as an earlier dump: that dump and its
        latest job, created False, nothing changed.
        """
        target = content_path(self._settings.dumps_dir, sha256)
        adopt_file(Path(tmp_path), target)
        with self._connections.transaction() as db:
            existing = self.find_by_sha(sha256)
            if existing is not None:
                job = self._jobs.latest_for_dump(existing["id"])
                if job is None:  # a dump whose job row was lost cannot stay unprocessed
                    job = self._jobs.enqueue(existing["id"], reason=reason)
                return existing, job, False
            dump_id = db.execute(
                "INSERT INTO dumps (sha256, size_bytes, received_at, source, filename, board_id, path, parse_report, "
                "fleet_id) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [
                    sha256,
                    int(size_bytes),
                    utc_now_iso(),
                    source,
                    filename,
                    board_id,
                    str(target.relative_to(self._settings.data_dir)),
                    json.dumps(parse_report),
                    int(fleet_id),
                ],
            ).lastrowid
            job = self._jobs.enqueue(dump_id, reason=reason)
        return self.get(dump_id), job, True

    def delete(self, dump_id: int) -> dict:
        """The dump's row, recordings (with their samples) and jobs, then its raw file: the row
        as it was. A dump whose job is running is a Conflict (its worker would write results for
        a dump that is gone)."""
        with self._connections.transaction() as db:
            dump = self.get(dump_id)
            if db.execute("SELECT 1 FROM jobs WHERE dump_id = ? AND state = 'running'", [dump_id]).fetchone():
                raise Conflict(f"dump {dump_id} is being fused now; delete it when its job has ended", code="busy")
            db.execute("DELETE FROM dumps WHERE id = ?", [dump_id])
        path = self.raw_path(dump)
        with contextlib.suppress(FileNotFoundError):  # after the commit: a row never points at a missing file
            os.chmod(path, 0o644)
            path.unlink()
        return dump

    def reject(
        self,
        tmp_path: Path,
        sha256: str,
        size_bytes: int,
        *,
        filename: str | None,
        code: str,
        message: str,
        fleet_id: int = 1,
    ) -> dict:
        """A refused upload: its bytes kept under rejected/ for forensics, counted per content
        and uploader's fleet (whose admins see it)."""
        target = content_path(self._settings.rejected_dir, sha256)
        adopt_file(Path(tmp_path), target)
        now = utc_now_iso()
        self._db.execute(
            "INSERT INTO rejected_uploads (sha256, fleet_id, size_bytes, first_received_at, last_received_at, "
            "filename, code, message, path) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT(sha256, fleet_id) DO UPDATE "
            "SET last_received_at = excluded.last_received_at, times_received = times_received + 1, "
            "code = excluded.code, message = excluded.message",
            [
                sha256,
                int(fleet_id),
                int(size_bytes),
                now,
                now,
                filename,
                code,
                message,
                str(target.relative_to(self._settings.data_dir)),
            ],
        )
        return next(
            self._db.query("SELECT * FROM rejected_uploads WHERE sha256 = ? AND fleet_id = ?", [sha256, int(fleet_id)])
        )

    def rejected(self, fleet_ids: list[int] | None = None) -> list[dict]:
        """Refused uploads, newest first: every fleet's (None) or those of `fleet_ids`."""
        if fleet_ids is None:
            return list(self._db.query("SELECT * FROM rejected_uploads ORDER BY last_received_at DESC"))
        marks = ", ".join("?" for _ in fleet_ids) or "NULL"
        return list(
            self._db.query(
                f"SELECT * FROM rejected_uploads WHERE fleet_id IN ({marks}) ORDER BY last_received_at DESC",
                list(fleet_ids),
            )
        )

    def prune_rejected(self, max_bytes: int, received_before: str) -> int:
        """Forget rejected uploads last sent before `received_before` (ISO time), then the oldest
        until the rest take at most `max_bytes`: their rows and their files. Returns how many."""
        with self._connections.transaction() as db:
            rows = list(
                db.query(
                    "SELECT id, path, size_bytes, last_received_at FROM rejected_uploads "
                    "ORDER BY last_received_at DESC, id DESC"
                )
            )
            kept_bytes, gone = 0, []
            for row in rows:
                kept_bytes += row["size_bytes"]
                if row["last_received_at"] < received_before or kept_bytes > max_bytes:
                    gone.append(row)
            for row in gone:
                db.execute("DELETE FROM rejected_uploads WHERE id = ?", [row["id"]])
            # the same bytes refused in two fleets are one file: it goes with its last row
            still = {r["path"] for r in db.query("SELECT DISTINCT path FROM rejected_uploads")}
        for row in gone:  # after the commit: a row never points at a deleted file
            if row["path"] in still:
                continue
            path = self._settings.data_dir / row["path"]
            with contextlib.suppress(FileNotFoundError):
                os.chmod(path, 0o644)
                path.unlink()
        return len(gone)
