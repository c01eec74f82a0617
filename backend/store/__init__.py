"""The store: everything the service keeps, and the only package that speaks SQL.

    store = SqliteStore(settings)         # create the data dir, migrate, connect per thread
    store.boards / .dumps / .jobs / .recordings / .trips   # the repositories of interface.py
    with store.transaction(): ...         # several calls, one unit of work

The use cases (backend/usecases/) talk to it through the protocols in interface.py only,
so that another store (PostgreSQL) can be added without touching them.
"""

from backend.store.db import connect, open_db
from backend.store.interface import Boards, Dumps, JobQueue, Recordings, Store, Trips, Workers
from backend.store.jobs import LeaseLost
from backend.store.recordings import SegmentResult, summarise
from backend.store.samples import COLUMN_DTYPES, UnknownField
from backend.store.sqlite import SqliteStore
from backend.store.trips import EventRow, TripWrite

__all__ = [
    "Boards",
    "COLUMN_DTYPES",
    "Dumps",
    "EventRow",
    "JobQueue",
    "LeaseLost",
    "Recordings",
    "SegmentResult",
    "SqliteStore",
    "Store",
    "TripWrite",
    "Trips",
    "UnknownField",
    "Workers",
    "connect",
    "open_db",
    "summarise",
]
