"""Trips and their events (SQLite): the transport library's report of a dump (or of a live
recording) as detected after fusion, and one row per shock, drop and tilt with a stable id
and the reviewer's mark and note.

A new detection of the same dump (a reprocess after a new calibration) replaces the trip in
place and matches each new event to an old one of the same kind within `match_tolerance_s`
(nearest first): a matched event keeps its id and its review; an old event with no match is
gone (the detection no longer finds it), and so is its review.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field

from backend.errors import NotFound
from backend.store.db import Repository, utc_now_iso


@dataclass
class EventRow:
    """One detected event as the store keeps it (`detail`: the event's `as_dict()`)."""

    kind: str  # shock, drop, tilt
    kind_index: int  # its position in the report's list of that kind
    t_s: float  # trip seconds
    utc_ms: int | None
    recording_id: int | None
    t_recording_s: float | None
    quality: str
    severity: str  # for the trip's profile
    verdict: str
    detail: dict


@dataclass
class TripWrite:
    """A detected trip: its report (or the error that stopped the detection) and its events."""

    board_id: int
    profile: str
    report: dict | None
    segments: list[dict]
    track: dict
    verdict: str | None
    counts: dict  # high, medium, low, excursions
    events: list[EventRow] = field(default_factory=list)
    error: str | None = None
    calibration_id: int | None = None
    detect_ms: float | None = None


_TRIP_JSON = ("report", "segments", "track")


def _trip(row: dict | None) -> dict | None:
    if row is None:
        return None
    for key in _TRIP_JSON:
        if isinstance(row.get(key), str):
            row[key] = json.loads(row[key])
    return row


def _event(row: dict) -> dict:
    row["detail"] = json.loads(row["detail"])
    row["reviewed"] = bool(row["reviewed"])
    return row


_EVENT_SELECT = """
    SELECT e.*, t.dump_id, b.serial AS board_serial
    FROM events e JOIN trips t ON t.id = e.trip_id JOIN boards b ON b.id = t.board_id
"""


def match_events(old: list[dict], new: list[EventRow], tolerance_s: float) -> dict[int, int]:
    """{index in `new`: id of the old event it is}: same kind, |dt| <= tolerance_s, the closest
    pairs first, each old event used once."""
    pairs = sorted(
        (abs(o["t_s"] - n.t_s), i, o["id"])
        for i, n in enumerate(new)
        for o in old
        if o["kind"] == n.kind and abs(o["t_s"] - n.t_s) <= tolerance_s
    )
    taken_new: dict[int, int] = {}
    taken_old: set[int] = set()
    for _, i, old_id in pairs:
        if i in taken_new or old_id in taken_old:
            continue
        taken_new[i] = old_id
        taken_old.add(old_id)
    return taken_new


class SqliteTrips(Repository):
    def put(
        self, write: TripWrite, *, dump_id: int | None = None, recording_id: int | None = None, tolerance_s: float
    ) -> int:
        """Store the trip of a dump or of a live recording (exactly one), replacing an earlier
        one; events are matched to the earlier ones to keep their ids and reviews."""
        if (dump_id is None) == (recording_id is None):
            raise ValueError("a trip belongs to a dump or to a recording")
        now = utc_now_iso()
        owner, owner_id = ("dump_id", dump_id) if dump_id is not None else ("recording_id", recording_id)
        values = dict(
            board_id=write.board_id,
            report=None if write.report is None else json.dumps(write.report, allow_nan=False),
            segments=json.dumps(write.segments, allow_nan=False),
            track=json.dumps(write.track, allow_nan=False),
            error=write.error,
            profile=write.profile,
            verdict=write.verdict,
            n_high=int(write.counts.get("high", 0)),
            n_medium=int(write.counts.get("medium", 0)),
            n_low=int(write.counts.get("low", 0)),
            n_excursions=int(write.counts.get("excursions", 0)),
            calibration_id=write.calibration_id,
            detect_ms=write.detect_ms,
            detected_at=now,
        )
        with self._connections.transaction() as db:
            row = next(db.query(f"SELECT id FROM trips WHERE {owner} = ?", [owner_id]), None)
            if row is None:
                cols = ", ".join([owner, *values])
                marks = ", ".join("?" for _ in range(len(values) + 1))
                trip_id = db.execute(
                    f"INSERT INTO trips ({cols}) VALUES ({marks})", [owner_id, *values.values()]
                ).lastrowid
            else:
                trip_id = row["id"]
                sets = ", ".join(f"{k} = ?" for k in values)
                db.execute(f"UPDATE trips SET {sets} WHERE id = ?", [*values.values(), trip_id])
            old = list(db.query("SELECT id, kind, t_s FROM events WHERE trip_id = ?", [trip_id]))
            matched = match_events(old, write.events, tolerance_s)
            gone = {o["id"] for o in old} - set(matched.values())
            for old_id in gone:
                db.execute("DELETE FROM events WHERE id = ?", [old_id])
            # kind_index is unique per trip: park the kept rows' indices out of the way first
            db.execute("UPDATE events SET kind_index = -1 - id WHERE trip_id = ?", [trip_id])
            for i, e in enumerate(write.events):
                fields = dict(
                    recording_id=e.recording_id,
                    kind=e.kind,
                    kind_index=e.kind_index,
                    t_s=float(e.t_s),
                    utc_ms=e.utc_ms,
                    t_recording_s=e.t_recording_s,
                    quality=e.quality,
                    severity=e.severity,
                    verdict=e.verdict,
                    detail=json.dumps(e.detail, allow_nan=False),
                    updated_at=now,
                )
                if i in matched:
                    sets = ", ".join(f"{k} = ?" for k in fields)
                    db.execute(f"UPDATE events SET {sets} WHERE id = ?", [*fields.values(), matched[i]])
                else:
                    fields = {"trip_id": trip_id, **fields, "created_at": now}
                    db.execute(
                        f"INSERT INTO events ({', '.join(fields)}) VALUES ({', '.join('?' for _ in fields)})",
                        list(fields.values()),
                    )
        return trip_id

    def for_dump(self, dump_id: int) -> dict | None:
        return _trip(next(self._db.query("SELECT * FROM trips WHERE dump_id = ?", [dump_id]), None))

    def for_recording(self, recording_id: int) -> dict | None:
        return _trip(next(self._db.query("SELECT * FROM trips WHERE recording_id = ?", [recording_id]), None))

    def of_board(self, board_id: int) -> list[dict]:
        return [_trip(r) for r in self._db.query("SELECT * FROM trips WHERE board_id = ? ORDER BY id", [board_id])]

    def events(
        self,
        *,
        trip_id: int | None = None,
        recording_id: int | None = None,
        kinds: Iterable[str] | None = None,
        severities: Iterable[str] | None = None,
        reviewed: bool | None = None,
    ) -> list[dict]:
        """Events of a trip or of a recording, in time order, filtered."""
        where, params = [], []
        if trip_id is not None:
            where.append("e.trip_id = ?")
            params.append(int(trip_id))
        if recording_id is not None:
            where.append("e.recording_id = ?")
            params.append(int(recording_id))
        for column, values in (("e.kind", kinds), ("e.severity", severities)):
            values = sorted(set(values or ()))
            if values:
                where.append(f"{column} IN ({', '.join('?' for _ in values)})")
                params += values
        if reviewed is not None:
            where.append("e.reviewed = ?")
            params.append(int(reviewed))
        sql = _EVENT_SELECT + (" WHERE " + " AND ".join(where) if where else "") + " ORDER BY e.t_s, e.id"
        return [_event(r) for r in self._db.query(sql, params)]

    def get_event(self, event_id: int) -> dict:
        row = next(self._db.query(_EVENT_SELECT + " WHERE e.id = ?", [int(event_id)]), None)
        if row is None:
            raise NotFound(f"no event {event_id}")
        return _event(row)

    def review(self, event_id: int, reviewed: bool, note: str, reviewer: str) -> dict:
        with self._connections.transaction() as db:
            self.get_event(event_id)
            db.execute(
                "UPDATE events SET reviewed = ?, review_note = ?, reviewed_by = ?, reviewed_at = ? WHERE id = ?",
                [int(reviewed), note, reviewer, utc_now_iso(), int(event_id)],
            )
        return self.get_event(event_id)

    def set_evaluation(
        self, trip_id: int, profile: str, verdict: str | None, counts: dict, severities: dict[tuple[str, int], tuple]
    ) -> None:
        """The trip's verdict and counts for `profile`, and each event's (severity, verdict)
        by (kind, kind_index): a new profile re-evaluated, nothing detected again."""
        with self._connections.transaction() as db:
            db.execute(
                "UPDATE trips SET profile = ?, verdict = ?, n_high = ?, n_medium = ?, n_low = ?, n_excursions = ? "
                "WHERE id = ?",
                [
                    profile,
                    verdict,
                    int(counts.get("high", 0)),
                    int(counts.get("medium", 0)),
                    int(counts.get("low", 0)),
                    int(counts.get("excursions", 0)),
                    trip_id,
                ],
            )
            for (kind, index), (severity, ev_verdict) in severities.items():
                db.execute(
                    "UPDATE events SET severity = ?, verdict = ? WHERE trip_id = ? AND kind = ? AND kind_index = ?",
                    [severity, ev_verdict, trip_id, kind, index],
                )
