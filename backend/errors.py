"""The errors a use case raises, each with the HTTP status and the stable code it is answered with.

The API answers every one as {"error": {"code", "message", ...extra}} (backend/app.py); the
CLI prints its message on one line and exits with the code for its status (backend/exits.py).
Defined below the store and the use cases so that every layer can raise them.
"""

from __future__ import annotations

from typing import Any


class ServiceError(Exception):
    """A request the service refuses or cannot honour: `status` (HTTP), `code` (stable, for
    scripts), `message` (a sentence for a person), and fields that help (`extra`)."""

    status: int = 400
    code: str = "bad_request"

    def __init__(self, message: str, *, status: int | None = None, code: str | None = None, **extra: Any):
        super().__init__(message)
        self.message = message
        if status is not None:
            self.status = status
        if code is not None:
            self.code = code
        self.extra = extra

    def body(self) -> dict:
        return {"error": {"code": self.code, "message": self.message, **self.extra}}


class BadRequest(ServiceError):
    status, code = 400, "bad_request"


class Unauthorized(ServiceError):
    """No credentials, or ones that are not (or no longer) valid: sign in first."""

    status, code = 401, "unauthorized"


class Forbidden(ServiceError):
    status, code = 403, "forbidden"


class NotFound(ServiceError, LookupError):
    status, code = 404, "not_found"


class Conflict(ServiceError):
    status, code = 409, "conflict"


class TooManyRequests(ServiceError):
    """Too many failed sign-ins for an account or from one address: wait `retry_after_s`."""

    status, code = 429, "too_many_requests"


class TooLarge(ServiceError, ValueError):
    status, code = 413, "too_large"


class Invalid(ServiceError, ValueError):
    """Well-formed but not acceptable: a file that is not a dump, a calibration for another board."""

    status, code = 422, "invalid"


class InsufficientStorage(ServiceError):
    """The data directory's disk (or the database) is full: nothing was stored, and it is not
    the sender's fault. Answered 507; a worker waits and tries again instead of failing the job."""

    status, code = 507, "insufficient_storage"


def storage_full(exc: BaseException) -> bool:
    """Is this the disk or the database being full (ENOSPC, EDQUOT, SQLITE_FULL)?"""
    import errno
    import sqlite3

    if isinstance(exc, InsufficientStorage):
        return True
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    if isinstance(exc, sqlite3.Error):
        return getattr(exc, "sqlite_errorcode", None) == sqlite3.SQLITE_FULL or "disk is full" in str(exc)
    return False


def disk_full_error(exc: BaseException | None = None) -> InsufficientStorage:
    return InsufficientStorage(
        "the server's disk is full: nothing was stored; free some space on the data "
        "directory's disk and send it again" + (f" ({exc})" if exc else "")
    )
