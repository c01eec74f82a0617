"""The CLI's exit codes and its one-line errors, in a module of their own so that the
commands (backend/commands/*) and their helpers import them without importing backend.cli,
which imports the commands. docs/cli.md lists the codes."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import typer

from backend.errors import ServiceError

EXIT_OK = 0
EXIT_USAGE = 2  # typer/click's own code for bad arguments
EXIT_BAD_INPUT = 3  # the input file is not something mrec can read
EXIT_NOT_FOUND = 4  # a named file, board, dump or recording does not exist
EXIT_IO = 5  # a port or directory could not be opened or written
EXIT_VERDICT = 6  # `mrec calibrate`: the session was read but the fit failed its checks
EXIT_DENIED = 7  # the permission check refused the action


def fail(message: str, code: int) -> typer.Exit:
    """Print a one-line error (no traceback) and return the Exit to raise."""
    typer.echo(f"mrec: error: {message}", err=True)
    return typer.Exit(code)


def exit_code_for(exc: ServiceError) -> int:
    if exc.status in (401, 403):
        return EXIT_DENIED
    if exc.status == 404:
        return EXIT_NOT_FOUND
    if exc.status in (400, 409, 413, 415, 422):
        return EXIT_BAD_INPUT
    return EXIT_IO


@contextlib.contextmanager
def refusals() -> Iterator[None]:
    """A use case's refusal (ServiceError) as the CLI's one-line error and exit code."""
    try:
        yield
    except ServiceError as exc:
        raise fail(exc.message, exit_code_for(exc)) from None
