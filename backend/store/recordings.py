"""Recordings (one per triggered segment of a dump, or one per live session) and the
writes that keep them consistent with their samples (SQLite).

A dump's recordings keep their ids across reprocessing (matched on board, segment index
and start tick), so a shared link to a recording survives a calibration change.
"""

from __future__ import annotations

import json
import math
from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from backend.errors import NotFound
from backend.store import samples as sample_store
from backend.store.boards import SqliteBoards
from backend.store.db import Connections, Repository, in_fleets, utc_now_iso


@dataclass
class SegmentResult:
    """What the worker made of one segment: its header facts and fused columns."""

    segment_index: int
    trigger: str
    start_tick: int | None
    rate_hz: float
    columns: Mapping[str, np.ndarray]
    start_utc_ms: int | None = None
    damage: dict = field(default_factory=dict)
    board_id: int | None = None  # when a dump holds segments of several boards; else the dump's board


def _finite(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def summarise(columns: Mapping[str, np.ndarray]) -> dict:
    """Numbers the recordings list shows without reading the series."""

    def stat(name: str, fn) -> float | None:
        a = columns.get(name)
        if a is None or len(a) == 0 or not np.isfinite(a).any():
            return None
        return _finite(fn(a[np.isfinite(a)]))

    return {
        "distance_m": stat("distance_m", np.max),
        "max_speed_mps": stat("speed_mps", np.max),
        "max_airspeed_mps": stat("airspeed_mps", np.max),
        "max_abs_roll_deg": stat("roll_deg", lambda a: np.max(np.abs(a))),
        "max_abs_pitch_deg": stat("pitch_deg", lambda a: np.max(np.abs(a))),
        "min_alt_m": stat("alt_m", np.min),
        "max_alt_m": stat("alt_m", np.max),
        "gps_fraction": stat("gps_valid", np.mean),
    }


def _utc_bounds(columns: Mapping[str, np.ndarray], fallback_start: int | None) -> tuple[int | None, int | None]:
    utc = np.asarray(columns.get("utc_ms", []), dtype=np.float64)
    good = utc[np.isfinite(utc) & (utc > 0)]
    if good.size:
        return int(good.min()), int(good.max())
    t = np.asarray(columns["t_s"], dtype=np.float64)
    if fallback_start and t.size:
        return int(fallback_start), int(fallback_start + 1000 * float(t[-1]))
    return None, None


def _row(row: dict | None) -> dict:
    if row is None:
        raise NotFound("no such recording")
    for key in ("damage", "summary"):
        if isinstance(row.get(key), str):
            row[key] = json.loads(row[key])
    return row


_SELECT = (
    "SELECT r.*, b.serial AS board_serial, b.fleet_id, b.name AS board_name, b.measures_airspeed "
    "FROM recordings r JOIN boards b ON b.id = r.board_id"
)


class SqliteRecordings(Repository):
    def __init__(self, connections: Connections, boards: SqliteBoards):
        super().__init__(connections)
        self._boards = boards

    def get(self, recording_id: int) -> dict:
        row = next(self._db.query(f"{_SELECT} WHERE r.id = ?", [recording_id]), None)
        if row is None:
            raise NotFound(f"no recording {recording_id}")
        return _row(row)

    def list(
        self,
        board_serial: int | None = None,
        start_utc_ms: int | None = None,
        end_utc_ms: int | None = None,
        dump_id: int | None = None,
        source: str | None = None,
        status: str | None = None,
        limit: int = 1000,
        offset: int = 0,
        oldest_first: bool = False,
        fleet_ids: Collection[int] | None = None,
    ) -> list[dict]:
        """Recordings overlapping [start_utc_ms, end_utc_ms], newest first (or oldest first);
        with `fleet_ids`, of those fleets' boards only."""
        clause, params = in_fleets("b.fleet_id", fleet_ids)
        where = [clause]
        for clause, value in (
            ("b.serial = ?", board_serial),
            ("r.dump_id = ?", dump_id),
            ("COALESCE(r.end_utc_ms, r.start_utc_ms) >= ?", start_utc_ms),
            ("r.start_utc_ms <= ?", end_utc_ms),
            ("r.source = ?", source),
            ("r.status = ?", status),
        ):
            if value is not None:
                where.append(clause)
                params.append(value if isinstance(value, str) else int(value))
        sql = _SELECT + (" WHERE " + " AND ".join(where) if where else "")
        way = "ASC" if oldest_first else "DESC"
        sql += f" ORDER BY r.start_utc_ms IS NULL, r.start_utc_ms {way}, r.segment_index {way}, r.id {way} LIMIT ? OFFSET ?"
        return [_row(r) for r in self._db.query(sql, [*params, limit, offset])]

    def read_series(
        self, recording_id: int, fields: Iterable[str], t_min_s: float | None = None, t_max_s: float | None = None
    ) -> dict[str, np.ndarray]:
        """Columns t_s + fields as float64 arrays, optionally only t_min_s <= t_s <= t_max_s."""
        return sample_store.read_series(self._db, recording_id, fields, t_min_s, t_max_s)

    # --- a dump's results ------------------------------------------------------------

    def replace_dump_results(
        self, dump_id: int, board_id: int, calibration_id: int | None, results: list[SegmentResult]
    ) -> list[int]:
        """Make the dump's recordings exactly `results`, in one transaction (the caller's, when
        it holds one), so a reader sees either the old results or the new ones, never a mix."""
        now = utc_now_iso()
        with self._connections.transaction() as db:
            existing = {
                (r["board_id"], r["segment_index"], r["start_tick"]): r["id"]
                for r in db.query(
                    "SELECT id, board_id, segment_index, start_tick FROM recordings WHERE dump_id = ?", [dump_id]
                )
            }
            kept: list[int] = []
            for res in results:
                kept.append(self._put_segment(db, dump_id, board_id, calibration_id, res, existing, now))
            for stale in existing.values():  # segments the new parse no longer finds
                db.execute("DELETE FROM recordings WHERE id = ?", [stale])
        return kept

    def _put_segment(
        self, db, dump_id: int, board_id: int, calibration_id: int | None, res: SegmentResult, existing: dict, now: str
    ) -> int:
        columns, n = sample_store.normalise_columns(res.columns)
        start_ms, end_ms = _utc_bounds(columns, res.start_utc_ms)
        t = columns["t_s"]
        values = dict(
            board_id=res.board_id if res.board_id is not None else board_id,
            dump_id=dump_id,
            source="dump",
            segment_index=int(res.segment_index),
            trigger=str(res.trigger),
            start_tick=None if res.start_tick is None else int(res.start_tick),
            start_utc_ms=start_ms,
            end_utc_ms=end_ms,
            rate_hz=float(res.rate_hz),
            n_samples=n,
            duration_s=float(t[-1] - t[0]) if n > 1 else 0.0,
            status="ready",
            damage=json.dumps(res.damage),
            summary=json.dumps(summarise(columns)),
            calibration_id=calibration_id,
            updated_at=now,
        )
        rec_id = existing.pop((values["board_id"], values["segment_index"], values["start_tick"]), None)
        if rec_id is None:
            values["created_at"] = now
            cols = ", ".join(values)
            rec_id = db.execute(
                f"INSERT INTO recordings ({cols}) VALUES ({', '.join('?' for _ in values)})", list(values.values())
            ).lastrowid
        else:
            sets = ", ".join(f"{k} = ?" for k in values)
            db.execute(f"UPDATE recordings SET {sets} WHERE id = ?", [*values.values(), rec_id])
            sample_store.delete_samples(db, rec_id)
        sample_store.write_chunks(db, rec_id, columns, n)
        return rec_id

    # --- live sessions ---------------------------------------------------------------

    def create_live(
        self,
        board_serial: int,
        rate_hz: float,
        *,
        trigger: str = "MANUAL",
        start_utc_ms: int | None = None,
        start_tick: int | None = None,
        fleet_id: int | None = None,
    ) -> int:
        """A live recording in state 'recording'; samples follow through `append_samples`."""
        now = utc_now_iso()
        with self._connections.transaction() as db:
            board = self._boards.get_or_create(board_serial, fleet_id)
            index = db.execute(
                "SELECT COALESCE(MAX(segment_index) + 1, 0) FROM recordings WHERE board_id = ? AND source = 'live'",
                [board["id"]],
            ).fetchone()[0]
            return db.execute(
                "INSERT INTO recordings (board_id, dump_id, source, segment_index, trigger, start_tick, start_utc_ms, "
                "end_utc_ms, rate_hz, status, calibration_id, created_at, updated_at) "
                "VALUES (?, NULL, 'live', ?, ?, ?, ?, ?, ?, 'recording', ?, ?, ?)",
                [
                    board["id"],
                    index,
                    trigger,
                    start_tick,
                    start_utc_ms,
                    start_utc_ms,
                    float(rate_hz),
                    board["calibration_id"],
                    now,
                    now,
                ],
            ).lastrowid

    def append_samples(self, recording_id: int, columns: Mapping[str, object]) -> int:
        """Append fused samples (FUSED_COLUMNS keys, equal-length arrays; missing ones NaN) in one transaction."""
        cols, n = sample_store.normalise_columns(columns)
        if n == 0:
            return 0
        with self._connections.transaction() as db:
            row = next(db.query("SELECT status, start_utc_ms FROM recordings WHERE id = ?", [recording_id]), None)
            if row is None:
                raise NotFound(f"no recording {recording_id}")
            if row["status"] != "recording":
                raise ValueError(f"recording {recording_id} is finished; no more samples")
            sample_store.write_chunks(db, recording_id, cols, n)
            total, t_last = db.execute(
                "SELECT COALESCE(SUM(n), 0), MAX(t_last_s) FROM samples WHERE recording_id = ?", [recording_id]
            ).fetchone()
            start_ms, end_ms = _utc_bounds(cols, row["start_utc_ms"])
            db.execute(
                "UPDATE recordings SET n_samples = ?, duration_s = ?, start_utc_ms = COALESCE(start_utc_ms, ?), "
                "end_utc_ms = COALESCE(?, end_utc_ms), updated_at = ? WHERE id = ?",
                [total, float(t_last or 0.0), start_ms, end_ms, utc_now_iso(), recording_id],
            )
        return n

    def update_live_damage(self, recording_id: int, damage: dict) -> bool:
        """Store the damage report (gaps so far) of a live recording that is still growing, so
        that a crash before it is closed leaves its gaps in the database. False if the recording
        is closed already: its final report is not overwritten."""
        with self._connections.transaction() as db:
            row = next(db.query("SELECT status FROM recordings WHERE id = ?", [recording_id]), None)
            if row is None:
                raise NotFound(f"no recording {recording_id}")
            if row["status"] != "recording":
                return False
            db.execute(
                "UPDATE recordings SET damage = ?, updated_at = ? WHERE id = ?",
                [json.dumps(damage), utc_now_iso(), recording_id],
            )
        return True

    def finish_live(self, recording_id: int, damage: dict | None = None) -> dict:
        """Close a live recording: status 'ready', its damage (gaps, CRC errors) and summary stored."""
        cols = self.read_series(recording_id, [c for c in sample_store.COLUMN_DTYPES if c != "t_s"])
        with self._connections.transaction() as db:
            db.execute(
                "UPDATE recordings SET status = 'ready', damage = ?, summary = ?, updated_at = ? WHERE id = ?",
                [json.dumps(damage or {}), json.dumps(summarise(cols)), utc_now_iso(), recording_id],
            )
        return self.get(recording_id)
