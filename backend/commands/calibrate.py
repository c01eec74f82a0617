"""`mrec calibrate DUMP --out cal.json [--install]`: a board's calibration from a recorded cube
session, written to a file and/or installed as the board's current calibration.

The session (docs/calibration.md) is found in the dump automatically; the verdict says what
to redo. A session with problems writes and installs nothing unless --force: a bad
calibration applied to a whole fleet's dumps does more harm than the datasheet figures.
--install goes through the same use case as `PUT /api/boards/{serial}/calibration`
(validated, versioned, the board's dumps queued for fusion with it).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import typer

from backend import exits
from backend.cli_options import DataDir, open_application, settings_from
from backend.command_inputs import read_calibration, read_dump
from backend.exits import EXIT_VERDICT

MIN_TURN_DEG, MAX_TURN_DEG = 1.0, 3600.0  # a gyro scale fitted from a smaller turn is noise; 0 divided by zero


def calibrate_command(
    ctx: typer.Context,
    dump: Path = typer.Argument(..., help="flash image holding the calibration session"),
    out: Path | None = typer.Option(None, "--out", help="calibration JSON to write"),
    install: bool = typer.Option(
        False,
        "--install",
        help="install it as the board's current calibration in the data directory (a new version; the board's dumps are fused again)",
    ),
    note: str = typer.Option("", "--note", help="with --install: why this calibration (shown in the history)"),
    reprocess: bool = typer.Option(
        True, "--reprocess/--no-reprocess", help="with --install: queue the board's dumps for fusion with it"
    ),
    data_dir: Path | None = DataDir,
    previous: Path | None = typer.Option(
        None, "--previous", help="the board's current calibration: its version + 1, and kept for parts not refitted"
    ),
    segment: list[int] | None = typer.Option(None, "--segment", help="segment index(es) of the session (default: all)"),
    rotation_deg: float = typer.Option(360.0, "--rotation-deg", help="the angle of each known turn"),
    report: Path | None = typer.Option(None, "--report", help="write the full fit report (JSON) here"),
    force: bool = typer.Option(False, "--force", help="write the calibration even if the verdict names problems"),
) -> None:
    """Fit accelerometer (eqs. 1-3), gyro, magnetometer and dp zero from a cube session."""
    # imported here, not at the top: every `mrec` command imports this module
    from fusion.calibration import CalibrationError, calibrate_segments

    if out is None and not install:
        raise exits.fail("give --out CAL.json, --install, or both", exits.EXIT_USAGE)
    if not (math.isfinite(rotation_deg) and MIN_TURN_DEG <= abs(rotation_deg) <= MAX_TURN_DEG):
        raise exits.fail(
            f"--rotation-deg {rotation_deg:g}: the angle of each known turn must be a number of degrees "
            f"between {MIN_TURN_DEG:g} and {MAX_TURN_DEG:g} (a full turn is 360)",
            exits.EXIT_USAGE,
        )
    if not dump.exists():
        raise exits.fail(f"{dump}: no such file", exits.EXIT_NOT_FOUND)
    if dump.is_dir():
        raise exits.fail(f"{dump}: is a directory", exits.EXIT_BAD_INPUT)
    prev = read_calibration(previous) if previous is not None else None
    parsed = read_dump(dump)
    wanted = set(segment or [])
    segs = [s for s in parsed.segments if s.n_records > 0 and (not wanted or s.segment_index in wanted)]
    if not segs:
        what = f"segment(s) {', '.join(map(str, sorted(wanted)))}" if wanted else "any sensor records"
        raise exits.fail(f"{dump}: the dump has no {what}", exits.EXIT_NOT_FOUND if wanted else exits.EXIT_BAD_INPUT)
    if prev is not None and prev.board_serial is not None and prev.board_serial != segs[0].board_serial:
        raise exits.fail(
            f"{previous}: calibration of board {prev.board_serial}, the dump is board {segs[0].board_serial}",
            exits.EXIT_BAD_INPUT,
        )
    try:
        result = calibrate_segments(segs, previous=prev, rotation_deg=rotation_deg)
    except CalibrationError as e:
        raise exits.fail(f"{dump}: {e}", exits.EXIT_BAD_INPUT)
    if report is not None:
        try:
            report.write_text(json.dumps(result.report(), indent=2, allow_nan=False, default=float))
        except OSError as e:
            raise exits.fail(f"{report}: cannot write: {e.strerror or e}", exits.EXIT_IO)
    cal = result.calibration
    typer.echo(f"board {cal.board_serial}: calibration version {cal.version}")
    typer.echo(f"  accelerometer: {result.accel.verdict()}")
    typer.echo(f"  gyro:          {result.gyro.verdict()}")
    typer.echo(f"  magnetometer:  {result.mag.verdict() if result.mag else 'not fitted'}")
    if not result.ok and not force:
        typer.echo(f"mrec: calibration not written: {result.verdict()} (--force writes it anyway)", err=True)
        raise typer.Exit(EXIT_VERDICT)
    if out is not None:
        try:
            out.write_text(cal.to_json())
        except OSError as e:
            raise exits.fail(f"{out}: cannot write: {e.strerror or e}", exits.EXIT_IO)
        typer.echo(f"{out}: written")
    if install:
        _install(ctx, cal, data_dir, note=note or f"mrec calibrate {dump.name}", reprocess=reprocess)


def _install(ctx: typer.Context, cal, data_dir: Path | None, *, note: str, reprocess: bool) -> None:
    """The board's current calibration, as the API's PUT installs it (the board added if new)."""
    from backend.permissions import Actor
    from backend.usecases.calibrations import install_calibration

    application = open_application(settings_from(data_dir), ctx)
    try:
        with exits.refusals():
            row, job_ids = install_calibration(
                application, Actor.cli(), int(cal.board_serial), cal, note=note, reprocess=reprocess, create_board=True
            )
    finally:
        application.close()
    queued = f"; {len(job_ids)} dump(s) queued for fusion" if job_ids else ""
    typer.echo(
        f"board {cal.board_serial}: calibration version {row['version']} installed in "
        f"{application.settings.data_dir}{queued}"
    )


def register(app: typer.Typer) -> None:
    app.command("calibrate")(calibrate_command)
