"""The SQLite store: one database file and the raw dumps in one data directory."""

from __future__ import annotations

from contextlib import AbstractContextManager
from typing import Any

from backend.settings import Settings
from backend.store.accounts import SqliteAccounts
from backend.store.boards import SqliteBoards
from backend.store.calibration_sessions import FileCalibrationSessions
from backend.store.db import Connections, open_db
from backend.store.dumps import SqliteDumps
from backend.store.jobs import SqliteJobs
from backend.store.migrations import schema_version
from backend.store.recordings import SqliteRecordings
from backend.store.trips import SqliteTrips
from backend.store.workers import SqliteWorkers


class SqliteStore:
    """Implements backend.store.interface.Store. Opening it creates the data directory and
    migrates the database once; each thread then talks to it on a connection of its own."""

    def __init__(self, settings: Settings):
        open_db(settings).close()  # create and migrate before anyone reads
        self.settings = settings
        self._connections = Connections(settings.db_path)
        self.boards = SqliteBoards(self._connections)
        self.calibration_sessions = FileCalibrationSessions(settings)
        self.jobs = SqliteJobs(self._connections)
        self.dumps = SqliteDumps(self._connections, settings, self.jobs)
        self.recordings = SqliteRecordings(self._connections, self.boards)
        self.trips = SqliteTrips(self._connections)
        self.workers = SqliteWorkers(self._connections)
        self.accounts = SqliteAccounts(self._connections)

    def transaction(self) -> AbstractContextManager[Any]:
        return self._connections.transaction()

    def schema_version(self) -> int:
        return schema_version(self._connections.get())

    def close(self) -> None:
        self._connections.close()
