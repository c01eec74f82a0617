"""Dumps: accept one (the one path every dump takes into the store), list and inspect them,
hand out their raw bytes, reprocess one.

Accepting decides dedup, validation and what is kept for forensics once, for a browser
upload, `mrec ingest FILE` and a flash downloaded over serial. The parse done here is the
only one whose report is kept: the worker decodes the records from the raw file and takes
the damage report and the boards from what this stored.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from backend import intake
from backend.permissions import Actor, Resource
from backend.times import ms_to_iso
from backend.usecases import accounts
from backend.usecases.context import App


@dataclass
class IntakeResult:
    status: str  # "created" | "duplicate" | "rejected"
    dump: dict | None = None
    job: dict | None = None
    error: dict | None = None  # {"code", "message", "looks_like"} when rejected
    rejected: dict | None = None
    salvage: dict = field(default_factory=dict)


def accept_received(
    app: App, actor: Actor, received: intake.Received, *, filename: str | None, source: str = "upload"
) -> IntakeResult:
    """A file already received into data_dir/tmp (the API streams the upload there first)."""
    try:
        app.permissions.require(actor, "dump.upload", Resource("dump"))
    except BaseException:
        received.tmp_path.unlink(missing_ok=True)
        raise
    return _accept(app, actor, received, filename=filename, source=source)


def accept_file(
    app: App,
    actor: Actor,
    path: str | os.PathLike,
    *,
    source: str = "upload",
    progress: Callable[[int], None] | None = None,
) -> IntakeResult:
    """`mrec ingest FILE`: the same path as an upload, from a file on disk (copied, never moved)."""
    app.permissions.require(actor, "dump.upload", Resource("dump"))
    path = Path(path)
    received = intake.receive(app.settings, intake.read_file(path, progress))
    return _accept(app, actor, received, filename=path.name, source=source)


def accept_bytes(
    app: App, actor: Actor, data: bytes, *, filename: str | None = None, source: str = "serial"
) -> IntakeResult:
    """A flash image downloaded over serial (or any bytes in memory)."""
    app.permissions.require(actor, "dump.upload", Resource("dump"))
    view = memoryview(data)
    received = intake.receive(app.settings, (view[i : i + intake.CHUNK] for i in range(0, len(view), intake.CHUNK)))
    return _accept(app, actor, received, filename=filename, source=source)


NOT_YOUR_BOARD = (
    "this dump is of a board in a fleet where you may not upload: ask an admin of that board's fleet to "
    "make you an operator there (the file is kept with your fleet's rejected uploads)"
)


def _accept(app: App, by: Actor, received: intake.Received, *, filename: str | None, source: str) -> IntakeResult:
    """Dedup, parse, keep and queue one received file. Never raises for bad content. Its boards
    seen for the first time join the uploader's fleet; the dump joins its board's fleet, which
    the uploader must be allowed to upload to: a board of a fleet where they may not is
    refused (the file kept with their fleet's rejected uploads), as are bytes stored there already."""
    from ingest.errors import DumpError
    from ingest.flash import parse_image

    dumps = app.store.dumps
    if received.size_bytes == 0:
        received.tmp_path.unlink(missing_ok=True)
        return IntakeResult(
            "rejected", error={"code": "empty", "message": "the file is empty (0 bytes)", "looks_like": "empty"}
        )
    home = app.permissions.home_fleet(by, "dump.upload")
    home_fleet_id = 1 if home is None else home

    def refuse(code: str, message: str, looks_like: str) -> IntakeResult:
        rejected = dumps.reject(
            received.tmp_path,
            received.sha256,
            received.size_bytes,
            filename=filename,
            code=code,
            message=message,
            fleet_id=home_fleet_id,
        )
        prune_rejected(app)
        return IntakeResult(
            "rejected", error={"code": code, "message": message, "looks_like": looks_like}, rejected=rejected
        )

    existing = dumps.find_by_sha(received.sha256)
    if existing is not None and not app.permissions.allowed(by, "dump.upload", Resource("dump", existing["id"])):
        return refuse("not_your_board", NOT_YOUR_BOARD, "dump")
    if existing is not None:
        dump, job, _ = dumps.store(
            received.tmp_path,
            received.sha256,
            received.size_bytes,
            source=source,
            filename=filename,
            board_id=existing["board_id"],
            parse_report={},
        )
        return IntakeResult("duplicate", dump=dump, job=job)
    try:
        parsed = parse_image(received.tmp_path.read_bytes())  # one copy in memory, at most the upload limit
    except DumpError as exc:
        return refuse(exc.code, exc.message, exc.looks_like)
    report = intake.parse_report(parsed)
    board_id = None
    fleet_id = home_fleet_id
    serials = intake.board_serials(parsed)
    if any(not app.permissions.allowed(by, "dump.upload", Resource("board", s)) for s in serials):
        return refuse("not_your_board", NOT_YOUR_BOARD, "dump")
    if serials:  # every board the dump names, so the worker only looks them up
        with app.store.transaction():
            boards = [app.store.boards.get_or_create(s, home) for s in serials]
        board_id, fleet_id = boards[0]["id"], boards[0]["fleet_id"]
    dump, job, created = dumps.store(
        received.tmp_path,
        received.sha256,
        received.size_bytes,
        source=source,
        filename=filename,
        board_id=board_id,
        parse_report=report,
        fleet_id=fleet_id,
    )
    if created:
        accounts.record(app, by, "dump.upload", fleet_id=fleet_id, target=f"dump {dump['id']}", filename=filename)
    return IntakeResult("created" if created else "duplicate", dump=dump, job=job, salvage=report["salvage"])


def prune_rejected(app: App) -> int:
    """Keep rejected/ bounded (settings.rejected_max_bytes, rejected_max_age_days): eight
    parallel 60 MB non-dumps once filled it with 480 MB in 3 s, kept for ever."""
    cutoff_ms = time.time() * 1000 - app.settings.rejected_max_age_days * 86_400_000
    return app.store.dumps.prune_rejected(app.settings.rejected_max_bytes, ms_to_iso(cutoff_ms))


def list_dumps(
    app: App, actor: Actor, board_serial: int | None = None, limit: int = 500, offset: int = 0
) -> list[dict]:
    app.permissions.require(actor, "dump.read", Resource("dump"))
    return app.store.dumps.list(
        board_serial, limit=limit, offset=offset, fleet_ids=app.permissions.fleets(actor, "dump.read")
    )


def get_dump(app: App, actor: Actor, dump_id: int) -> dict:
    app.permissions.require(actor, "dump.read", Resource("dump", dump_id))
    return app.store.dumps.get(dump_id)


def raw_file(app: App, actor: Actor, dump_id: int) -> tuple[Path, str]:
    """The dump's bytes exactly as received: (path, the name to download it under)."""
    app.permissions.require(actor, "dump.read", Resource("dump", dump_id))
    dump = app.store.dumps.get(dump_id)
    return app.store.dumps.raw_path(dump), dump["filename"] or f"dump-{dump['sha256'][:12]}.bin"


def dump_jobs(app: App, actor: Actor, dump_id: int) -> list[dict]:
    app.permissions.require(actor, "dump.read", Resource("dump", dump_id))
    app.store.dumps.get(dump_id)
    return app.store.jobs.for_dump(dump_id)


def reprocess_dump(app: App, actor: Actor, dump_id: int) -> dict:
    """Queue the dump's fusion again (e.g. with its board's current calibration); its job."""
    app.permissions.require(actor, "dump.reprocess", Resource("dump", dump_id))
    with app.store.transaction():
        app.store.dumps.get(dump_id)
        return app.store.jobs.enqueue(dump_id, reason="reprocess")


def delete_dump(app: App, actor: Actor, dump_id: int) -> dict:
    """The dump goes, with its recordings, samples and jobs, and its raw bytes (an admin of its
    fleet): the dump's row as it was. Its boards and their calibrations stay."""
    app.permissions.require(actor, "dump.delete", Resource("dump", dump_id))
    dump = app.store.dumps.delete(dump_id)
    accounts.record(
        app,
        actor,
        "dump.delete",
        fleet_id=dump["fleet_id"],
        target=f"dump {dump_id}",
        sha256=dump["sha256"],
        filename=dump["filename"],
        recordings=dump["recording_ids"],
    )
    return dump


def list_rejected(app: App, actor: Actor) -> list[dict]:
    """Refused uploads (not readable dumps, or of another fleet's board); their bytes are kept
    under rejected/ in the data dir. Each is in its uploader's fleet, whose admins see it."""
    app.permissions.require(actor, "audit.read", Resource("rejected_upload"))
    return app.store.dumps.rejected(fleet_ids=app.permissions.fleets(actor, "audit.read"))
