"""Fusion jobs: a queue in SQLite that several worker processes share.

A claim is one UPDATE ... RETURNING, so two workers can never take the same job. The
claim is a lease: the worker renews it with every progress report; a worker that dies
(even by SIGKILL) stops renewing, and after `lease_s` another worker claims the job
again. Results are written under a fence (`lease_owner` must still be the writer), so a
worker that lost its lease cannot write over the one that took over.
"""

from __future__ import annotations

import json
import time
from collections.abc import Collection, Iterable

from backend.errors import NotFound
from backend.store.db import Repository, in_fleets, utc_now_iso

QUEUED, RUNNING, DONE, FAILED = "queued", "running", "done", "failed"


class LeaseLost(RuntimeError):
    """This worker no longer owns the job (its lease expired and another worker took it)."""


def _row(row: dict | None) -> dict | None:
    if row is not None and isinstance(row.get("result"), str):
        row["result"] = json.loads(row["result"])
    return row


class SqliteJobs(Repository):
    def _rows(self, sql: str, params: Iterable = ()) -> list[dict]:
        return [_row(r) for r in self._db.query(sql, list(params))]

    def enqueue(self, dump_id: int, reason: str = "upload") -> dict:
        """Queue a fusion job for the dump, unless one is already queued (no pile-up on repeated reprocess)."""
        with self._connections.transaction() as db:
            queued = self._rows(
                "SELECT * FROM jobs WHERE dump_id = ? AND state = 'queued' ORDER BY id DESC LIMIT 1", [dump_id]
            )
            if queued:
                return queued[0]
            now = utc_now_iso()
            job_id = db.execute(
                "INSERT INTO jobs (kind, dump_id, reason, created_at, updated_at) VALUES ('fuse_dump', ?, ?, ?, ?)",
                [dump_id, reason, now, now],
            ).lastrowid
            db.execute("UPDATE dumps SET status = 'queued' WHERE id = ? AND status != 'processing'", [dump_id])
            return self.get(job_id)

    def get(self, job_id: int) -> dict:
        rows = self._rows("SELECT * FROM jobs WHERE id = ?", [job_id])
        if not rows:
            raise NotFound(f"no job {job_id}")
        return rows[0]

    def latest_for_dump(self, dump_id: int) -> dict | None:
        rows = self._rows("SELECT * FROM jobs WHERE dump_id = ? ORDER BY id DESC LIMIT 1", [dump_id])
        return rows[0] if rows else None

    def for_dump(self, dump_id: int) -> list[dict]:
        return self._rows("SELECT * FROM jobs WHERE dump_id = ? ORDER BY id DESC", [dump_id])

    def list(self, state: str | None = None, limit: int = 200, fleet_ids: Collection[int] | None = None) -> list[dict]:
        """Newest first; with `fleet_ids`, the jobs of those fleets' dumps only."""
        fleets, params = in_fleets("d.fleet_id", fleet_ids)
        where = f"WHERE dump_id IN (SELECT d.id FROM dumps d WHERE {fleets})" if fleet_ids is not None else "WHERE 1"
        if state:
            where, params = f"{where} AND state = ?", [*params, state]
        return self._rows(f"SELECT * FROM jobs {where} ORDER BY id DESC LIMIT ?", [*params, limit])

    def by_ids(self, ids: list[int]) -> list[dict]:
        marks = ",".join("?" for _ in ids)
        return self._rows(f"SELECT * FROM jobs WHERE id IN ({marks})", ids)

    def active(self) -> list[dict]:
        return self._rows("SELECT * FROM jobs WHERE state IN ('queued', 'running')")

    def changed_since(self, updated_at: str) -> list[dict]:
        return self._rows("SELECT * FROM jobs WHERE updated_at >= ?", [updated_at])

    def counts_by_state(self) -> dict[str, int]:
        return {r["state"]: r["n"] for r in self._db.query("SELECT state, COUNT(*) AS n FROM jobs GROUP BY state")}

    def claim(self, owner: str, lease_s: float, max_attempts: int = 3) -> dict | None:
        """Take the oldest queued job, or one whose worker's lease expired. None when idle.

        A job already claimed max_attempts times whose lease expired again is failed: a dump
        that kills its worker every time must not take the whole fleet of workers down with it.
        """
        with self._connections.transaction() as db:
            now = time.time()
            stamp = utc_now_iso()
            crashed = db.execute(
                "UPDATE jobs SET state = 'failed', stage = 'failed', lease_owner = NULL, finished_at = ?, "
                "updated_at = ?, error = 'worker stopped ' || attempts || ' times while processing this dump "
                "(lease expired)' WHERE state = 'running' AND lease_expires < ? AND attempts >= ? RETURNING dump_id",
                [stamp, stamp, now, max_attempts],
            ).fetchall()
            for (dump_id,) in crashed:
                db.execute("UPDATE dumps SET status = 'failed' WHERE id = ?", [dump_id])
            row = db.execute(
                """
                UPDATE jobs SET state = 'running', stage = 'claimed', percent = 0, attempts = attempts + 1,
                       lease_owner = ?, lease_expires = ?, started_at = COALESCE(started_at, ?), updated_at = ?
                WHERE id = (
                    SELECT id FROM jobs
                    WHERE (state = 'queued' OR (state = 'running' AND lease_expires < ?))
                      AND NOT EXISTS (SELECT 1 FROM jobs other WHERE other.dump_id = jobs.dump_id
                                      AND other.id != jobs.id AND other.state = 'running'
                                      AND other.lease_expires >= ?)
                    ORDER BY id LIMIT 1
                )
                RETURNING id
                """,
                [owner, now + lease_s, stamp, stamp, now, now],
            ).fetchone()
            if row is None:
                return None
            job = self.get(row[0])
            db.execute("UPDATE dumps SET status = 'processing' WHERE id = ?", [job["dump_id"]])
            return job

    def report(self, job_id: int, owner: str, stage: str, percent: float, lease_s: float) -> None:
        """Progress, which also renews the lease. Raises LeaseLost when another worker owns the job."""
        cur = self._db.execute(
            "UPDATE jobs SET stage = ?, percent = ?, lease_expires = ?, updated_at = ? "
            "WHERE id = ? AND lease_owner = ? AND state = 'running'",
            [stage, round(float(percent), 1), time.time() + lease_s, utc_now_iso(), job_id, owner],
        )
        if cur.rowcount != 1:
            raise LeaseLost(f"job {job_id} is no longer owned by {owner}")

    def renew(self, job_id: int, owner: str, lease_s: float) -> bool:
        """The heartbeat: extend the lease without a progress report. False once it is lost."""
        cur = self._db.execute(
            "UPDATE jobs SET lease_expires = ? WHERE id = ? AND lease_owner = ? AND state = 'running'",
            [time.time() + lease_s, job_id, owner],
        )
        return cur.rowcount == 1

    def fence(self, job_id: int, owner: str) -> None:
        """Inside the results transaction: proceed only while this worker still owns the job."""
        row = next(self._db.query("SELECT lease_owner, state FROM jobs WHERE id = ?", [job_id]), None)
        if row is None or row["lease_owner"] != owner or row["state"] != RUNNING:
            raise LeaseLost(f"job {job_id} is no longer owned by {owner}")

    def mark_done(self, job_id: int, result: dict) -> None:
        """Caller holds the results transaction and has passed `fence`."""
        stamp = utc_now_iso()
        self._db.execute(
            "UPDATE jobs SET state = 'done', stage = 'done', percent = 100, lease_owner = NULL, lease_expires = NULL, "
            "error = NULL, result = ?, finished_at = ?, updated_at = ? WHERE id = ?",
            [json.dumps(result), stamp, stamp, job_id],
        )

    def mark_failed(self, job_id: int, owner: str, message: str) -> bool:
        with self._connections.transaction() as db:
            stamp = utc_now_iso()
            row = db.execute(
                "UPDATE jobs SET state = 'failed', stage = 'failed', lease_owner = NULL, lease_expires = NULL, "
                "error = ?, finished_at = ?, updated_at = ? WHERE id = ? AND lease_owner = ? AND state = 'running' "
                "RETURNING dump_id",
                [message, stamp, stamp, job_id, owner],
            ).fetchone()
            if row is None:
                return False
            db.execute("UPDATE dumps SET status = 'failed' WHERE id = ?", [row[0]])
            return True

    def release(self, job_id: int, owner: str) -> bool:
        """Give the job back to the queue without counting the attempt (the worker could not
        write for a reason that is not the dump's: a full disk). False if it was not ours."""
        with self._connections.transaction() as db:
            row = db.execute(
                "UPDATE jobs SET state = 'queued', stage = 'queued', percent = 0, lease_owner = NULL, "
                "lease_expires = NULL, attempts = MAX(attempts - 1, 0), updated_at = ? "
                "WHERE id = ? AND lease_owner = ? AND state = 'running' RETURNING dump_id",
                [utc_now_iso(), job_id, owner],
            ).fetchone()
            if row is None:
                return False
            db.execute("UPDATE dumps SET status = 'queued' WHERE id = ?", [row[0]])
            return True
