"""What every `mrec` command that uses the store shares: --data-dir means the same everywhere,
and the application (backend/application.py) the command's use cases run against."""

from __future__ import annotations

from pathlib import Path

import typer

from backend.exits import EXIT_BAD_INPUT, EXIT_IO, fail
from backend.settings import Settings, load_settings

DataDir = typer.Option(
    None,
    "--data-dir",
    envvar="MREC_DATA_DIR",
    file_okay=False,
    dir_okay=True,
    help="Data directory (database and raw dumps). Default: $MREC_DATA_DIR, else a per-user directory.",
)


def settings_from(data_dir: Path | None, **overrides) -> Settings:
    try:
        return load_settings(data_dir, **overrides)
    except ValueError as exc:
        raise fail(str(exc), EXIT_BAD_INPUT) from None


def policy_of(ctx: typer.Context | None):
    """The permission policy for this run: the application's FleetPolicy (None; the CLI itself
    acts as Actor.cli(), with every right on its data directory), unless the caller of the CLI
    passed one in the context object (`app(obj={"policy": deny_all})`, as the permission test does)."""

    obj = ctx.obj if ctx is not None and isinstance(ctx.obj, dict) else {}
    return obj.get("policy")


def open_application(settings: Settings, ctx: typer.Context | None = None):
    """The application this command runs its use cases against (store opened and migrated)."""
    from backend.application import Application

    try:
        return Application(settings, policy=policy_of(ctx))
    except OSError as exc:
        raise fail(f"cannot open the data directory {settings.data_dir}: {exc}", EXIT_IO) from None
