"""One SQLite file per data directory, opened the same way by every process, and talked to
in one style: sqlite-utils' `db.query(sql, params)` for rows (as dicts) and
`db.execute(sql, params)` for writes and single values. (Its table API is not used: every
statement stays visible SQL, and a write transaction is always BEGIN IMMEDIATE.)

WAL lets the API read while a worker writes; foreign keys are on for every connection
(SQLite's default is off); a busy timeout turns lock contention between the API, the
workers and `mrec ingest` into a short wait instead of an error.
"""

from __future__ import annotations

import contextlib
import sqlite3
import threading
import weakref
from collections.abc import Collection, Iterator
from pathlib import Path

import sqlite_utils

from backend.settings import Settings
from backend.times import ms_to_iso, utc_now_iso  # noqa: F401  (the store's time stamps)

BUSY_TIMEOUT_MS = 30_000


def connect(path: str | Path) -> sqlite_utils.Database:
    """A connection with the pragmas every process needs; no migration (see `open_db`)."""
    # isolation_level=None: no implicit BEGIN; transactions are explicit (write_txn).
    conn = sqlite3.connect(str(path), timeout=BUSY_TIMEOUT_MS / 1000, check_same_thread=False, isolation_level=None)
    db = sqlite_utils.Database(conn, execute_plugins=False)
    db.execute(f"PRAGMA busy_timeout={BUSY_TIMEOUT_MS}")
    db.execute("PRAGMA journal_mode=WAL")
    db.execute("PRAGMA synchronous=NORMAL")  # durable across app crashes in WAL; fsync at checkpoints
    db.execute("PRAGMA foreign_keys=ON")
    return db


def open_db(settings: Settings) -> sqlite_utils.Database:
    """Open (creating if needed) the data directory's database at the latest schema."""
    from backend.store.migrations import migrate

    settings.ensure_dirs()
    db = connect(settings.db_path)
    migrate(db)
    return db


@contextlib.contextmanager
def write_txn(db: sqlite_utils.Database) -> Iterator[sqlite_utils.Database]:
    """BEGIN IMMEDIATE: take the write lock up front, so a read-then-write transaction
    never fails half-way with SQLITE_BUSY when another process writes first."""
    db.execute("BEGIN IMMEDIATE")
    try:
        yield db
    except BaseException:
        if db.conn.in_transaction:
            db.execute("ROLLBACK")
        raise
    else:
        db.execute("COMMIT")


class Connections:
    """One connection per thread of this process, opened on the thread's first use.

    sqlite3 connections are not for sharing between threads, and opening one per call
    costs its pragmas every time; a thread keeps its own (a request's thread-pool thread,
    the event loop's, a live recorder's, a worker's heartbeat). A thread that ends drops its
    connection with it; `close()` closes those still open.
    """

    def __init__(self, path: Path):
        self.path = path
        self._local = threading.local()
        self._open: weakref.WeakSet[sqlite_utils.Database] = weakref.WeakSet()
        self._lock = threading.Lock()
        self._closed = False

    def get(self) -> sqlite_utils.Database:
        if self._closed:
            raise RuntimeError("the store is closed")
        db = getattr(self._local, "db", None)
        if db is None:
            db = self._local.db = connect(self.path)
            self._local.depth = 0
            with self._lock:
                self._open.add(db)
        return db

    @contextlib.contextmanager
    def transaction(self) -> Iterator[sqlite_utils.Database]:
        """A write transaction on this thread's connection; nested ones join the outer one,
        so a use case can make several store calls one unit of work."""
        db = self.get()
        if self._local.depth:
            self._local.depth += 1
            try:
                yield db
            finally:
                self._local.depth -= 1
            return
        self._local.depth = 1
        try:
            with write_txn(db):
                yield db
        finally:
            self._local.depth = 0

    def close(self) -> None:
        self._closed = True
        with self._lock:
            dbs = list(self._open)
            self._open.clear()
        for db in dbs:
            with contextlib.suppress(Exception):
                db.close()


class Repository:
    """A table's (or a few tables') SQL, on the calling thread's connection."""

    def __init__(self, connections: Connections):
        self._connections = connections

    @property
    def _db(self) -> sqlite_utils.Database:
        return self._connections.get()


def in_fleets(column: str, fleet_ids: Collection[int] | None) -> tuple[str, list[int]]:
    """A WHERE clause keeping rows of those fleets (every row when None, none when empty)."""
    if fleet_ids is None:
        return "1", []
    ids = sorted({int(f) for f in fleet_ids})
    if not ids:
        return "0", []
    return f"{column} IN ({', '.join('?' for _ in ids)})", ids
