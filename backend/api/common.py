"""What every router shares: the application and the actor of a request, and one error shape.

Every 4xx answers {"error": {"code": "...", "message": "..."}} (plus fields that help,
like "looks_like"), so the dashboard shows a sentence and scripts branch on the code.
The use cases raise backend.errors.ServiceError; a router raises ApiError (the same thing)
for what only HTTP can get wrong, such as a body that is not multipart.
"""

from __future__ import annotations

import asyncio
from collections.abc import Coroutine
from typing import Annotated, Any, Literal

from annotated_types import Interval
from fastapi import Depends
from pydantic import BaseModel, StringConstraints
from starlette.requests import HTTPConnection

from backend.application import Application
from backend.errors import ServiceError
from backend.permissions import Actor
from transport.profiles import PROFILES

# An id or serial in a path or query: SQLite integers are 64-bit, so a larger number is
# refused as invalid (422) instead of failing in the database driver (a 500).
SQL_INT_MAX = (1 << 63) - 1
SqlInt = Annotated[int, Interval(ge=-(1 << 63), le=SQL_INT_MAX)]
SqlOffset = Annotated[int, Interval(ge=0, le=SQL_INT_MAX)]

# Every string a user can set is bounded and printable, so one request cannot make every
# list answer carry megabytes (a 5 MB board name did) or smuggle NUL bytes into the store.
# The patterns are in /openapi.json, so clients see the rule the server applies.
NAME_MAX, NOTE_MAX, TEXT_MAX = 80, 4000, 500
_NO_CONTROL = r"\x00-\x1f\x7f"
# one line, no control characters, no leading or trailing white space
OneLine = Annotated[
    str,
    StringConstraints(
        min_length=1, max_length=NAME_MAX, pattern=rf"^[^\s{_NO_CONTROL}](?:[^{_NO_CONTROL}]*[^\s{_NO_CONTROL}])?$"
    ),
]
# free text: line breaks and tabs allowed, other control characters not
FreeText = Annotated[str, StringConstraints(max_length=NOTE_MAX, pattern=r"^[^\x00-\x08\x0b\x0c\x0e-\x1f\x7f]*$")]
ShortText = Annotated[str, StringConstraints(max_length=TEXT_MAX, pattern=r"^[^\x00-\x08\x0b\x0c\x0e-\x1f\x7f]*$")]


# an event profile's name (transport/profiles.py), as the schema's enum
ProfileName = Literal[tuple(PROFILES)]


class EventCounts(BaseModel):
    """A trip's (or a fleet's) events by severity for the board's event profile, and the
    minutes beyond its temperature or pressure-altitude limits (excursions)."""

    high: int
    medium: int
    low: int
    excursions: int


def event_counts(row: dict) -> EventCounts:
    """The counts of a board or dump row (columns events_high, ...; none yet: zeros)."""
    return EventCounts(**{k: int(row.get(f"events_{k}") or 0) for k in ("high", "medium", "low", "excursions")})


class ErrorBody(BaseModel):
    code: str
    message: str
    looks_like: str | None = None


class ErrorResponse(BaseModel):
    error: ErrorBody


class ApiError(ServiceError):
    def __init__(self, status_code: int, code: str, message: str, **extra: Any):
        super().__init__(message, status=status_code, code=code, **extra)


ERRORS = {
    400: {"model": ErrorResponse},
    403: {"model": ErrorResponse},
    404: {"model": ErrorResponse},
    422: {"model": ErrorResponse},
}


def get_application(conn: HTTPConnection) -> Application:
    """The application create_app built (backend/application.py): the one dependency routers take."""
    return conn.app.state.application


def get_actor(conn: HTTPConnection) -> Actor:
    """Who sends this request. Anonymous until there are accounts (the accounts issue reads a
    session here); the permission check (backend/permissions.py) decides what they may do."""
    return Actor.anonymous()


App = Annotated[Application, Depends(get_application)]
Caller = Annotated[Actor, Depends(get_actor)]


async def until_first_returns(*coroutines: Coroutine) -> None:
    """Run the coroutines as tasks until one ends (its error, if any, dropped), then cancel
    the rest: the two directions of a WebSocket, where either side closing ends both."""
    tasks = [asyncio.create_task(c) for c in coroutines]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
