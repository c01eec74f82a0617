"""`mrec report`: a dump's trip report as a PDF (docs/report.md)."""

from __future__ import annotations

from enum import Enum
from pathlib import Path

import typer

from backend.cli_options import DataDir, open_application, settings_from

SQL_INT_MAX = (1 << 63) - 1


class Paper(str, Enum):
    a4 = "a4"
    letter = "letter"


def register(app: typer.Typer) -> None:
    @app.command()
    def report(
        ctx: typer.Context,
        dump_id: int = typer.Argument(..., help="Dump id (see the dashboard or GET /api/dumps)."),
        out: Path = typer.Option(..., "--out", "-o", help="The PDF file to write."),
        paper: Paper = typer.Option(Paper.a4, "--paper", help="a4 or letter (US Letter)."),
        profile: str | None = typer.Option(
            None, "--profile", help="Judge by this event profile (default: the board's)."
        ),
        data_dir: Path | None = DataDir,
    ) -> None:
        """Write a dump's trip report (verdict, legs, map, events, charts, evidence) as PDF.
        Exit 4 when the dump does not exist, 3 when it has no trip (still fusing, or failed)."""
        from backend.errors import NotFound
        from backend.exits import EXIT_IO, EXIT_NOT_FOUND, fail, refusals
        from backend.permissions import Actor
        from backend.usecases import reports

        settings = settings_from(data_dir)
        if not -SQL_INT_MAX - 1 <= dump_id <= SQL_INT_MAX:
            raise fail(f"no dump {dump_id} in {settings.data_dir}", EXIT_NOT_FOUND)
        application = open_application(settings, ctx)
        try:
            with refusals():
                try:
                    pdf = reports.trip_report_pdf(application, Actor.cli(), dump_id, paper=paper.value, profile=profile)
                except NotFound as exc:
                    raise NotFound(f"{exc.message} in {settings.data_dir}") from None
            try:
                out.write_bytes(pdf)
            except OSError as exc:
                raise fail(f"cannot write {out}: {exc}", EXIT_IO) from None
            typer.echo(f"{out}: trip report of dump {dump_id}, {len(pdf):,} bytes")
        finally:
            application.close()
