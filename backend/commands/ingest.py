"""`mrec ingest`: dumps from files, or downloaded from a board on a serial port, through
the same path as a browser upload (stored raw, deduplicated, queued, fused)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import typer

from backend.cli_options import DataDir, open_application, settings_from
from backend.permissions import Actor


def _error(console, message: str) -> None:
    """One error line, as every command prints them (docs/cli.md), in red on a terminal."""
    console.print(f"mrec: error: {message}", style="red", markup=False, highlight=False)


def _report(console, name: str, res, exit_bad: int) -> tuple[int | None, int]:
    """Print one intake result; (job id or None, exit code contribution)."""
    if res.status == "rejected":
        _error(console, f"{name}: rejected: {res.error['message']}")
        return None, exit_bad
    lost = (res.salvage or {}).get("lost")
    if lost:
        console.print(f"[yellow]{name}: salvaged; lost: {'; '.join(lost)}[/yellow]")
    if res.status == "duplicate":
        console.print(f"{name}: already stored as dump {res.dump['id']}")
    return res.job["id"], 0


def _fuse_and_wait(application, actor: Actor, jobs: dict[int, str], exit_bad: int, console) -> int:
    """Run a worker in this process until every job in `jobs` is done or failed, with progress bars.
    Another `mrec worker` on the same data dir may take some of them: that is fine."""
    from rich.progress import BarColumn, Progress, TextColumn

    from backend.usecases.jobs import get_job
    from backend.worker import Worker

    code = 0
    worker = Worker(application.settings, app=application)
    done = threading.Event()

    def work() -> None:
        while not done.is_set():
            if worker.run_one() is None:
                done.wait(0.1)

    thread = threading.Thread(target=work, daemon=True)
    thread.start()
    pending = set(jobs)
    try:
        with Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.percentage:>3.0f}%"),
            TextColumn("{task.fields[stage]}"),
            console=console,
        ) as bar:
            tasks = {j: bar.add_task(f"fusing {jobs[j]}", total=100, stage="queued") for j in jobs}
            while pending:
                for job_id in sorted(pending):
                    job = get_job(application, actor, job_id)
                    bar.update(tasks[job_id], completed=job["percent"], stage=job["stage"])
                    if job["state"] == "failed":
                        _error(bar.console, f"{jobs[job_id]}: fusion failed: {job['error']}")
                        code = exit_bad
                    elif job["state"] == "done":
                        ids = job["result"]["recording_ids"]
                        bar.console.print(f"{jobs[job_id]}: dump {job['dump_id']}, recordings {ids}")
                    if job["state"] in ("done", "failed"):
                        pending.discard(job_id)
                time.sleep(0.1)
    finally:
        done.set()
        thread.join()
        worker.close()
    return code


def _download(application, actor: Actor, port: str, baud: int, watch: bool, console, fail, exit_io: int):
    """Yield (name, intake result) per board downloaded from `port`; with watch, one per
    board plugged in until Ctrl-C."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from backend.usecases.flash import download_board_flash
    from ingest.flash_download import DownloadError
    from ingest.serial_link import BoardLink, LinkError

    link = BoardLink(port, baud, reconnect=True, queue_size=0)
    said = False
    while True:
        try:
            link.open(timeout=5.0)
            break
        except LinkError as exc:
            if not watch:
                raise fail(str(exc), exit_io) from None
            if not said:
                console.print(f"waiting for a board on {port} ({exc})")
                said = True
            link = BoardLink(port, baud, reconnect=True, queue_size=0)
            time.sleep(2.0)
    state = None
    try:
        while True:
            ident = link.identity()
            name = f"board {ident.board_serial} on {port}"
            if state is not None and state.board_serial != ident.board_serial:
                console.print(f"[yellow]another board is on {port} now: its download starts afresh[/yellow]")
                state = None  # a partial download of one board never resumes on another
            with Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.fields[pages]}"),
                TimeRemainingColumn(),
                console=console,
            ) as bar:
                task = bar.add_task(f"downloading {name}", total=1.0, pages="")

                def on_progress(p, task=task, bar=bar):
                    bar.update(
                        task,
                        completed=p.fraction,
                        pages=f"{p.pages_done}/{p.pages_total} pages" + (f", {p.retries} retried" if p.retries else ""),
                    )

                try:
                    result = download_board_flash(
                        application, actor, link, board_serial=ident.board_serial, progress=on_progress, resume=state
                    )
                    state = None
                except DownloadError as exc:
                    console.print(f"[red]{name}: {exc}; will resume when it is back[/red]")
                    state = exc.state
                    if not watch:
                        raise fail(f"download from {port} did not finish: {exc}", exit_io) from None
                    link.wait_connected()
                    continue
            yield name, result
            if not watch:
                return
            console.print(f"waiting for the next board on {port} (unplug this one)")
            while link.connected:
                time.sleep(0.2)
            link.wait_connected()
    finally:
        link.close()


def register(app: typer.Typer) -> None:
    @app.command()
    def ingest(
        ctx: typer.Context,
        files: list[Path] | None = typer.Argument(None, help="Flash dump files (images read from a board)."),
        serial_port: str | None = typer.Option(
            None,
            "--serial",
            help="Download the flash of the board on this serial port (or pyserial URL) instead of reading files.",
        ),
        baud: int = typer.Option(115200, "--baud", help="Baud rate for --serial."),
        watch: bool = typer.Option(
            False,
            "--watch",
            help="With --serial: keep going, downloading every board plugged into the port, until Ctrl-C.",
        ),
        data_dir: Path | None = DataDir,
        wait: bool = typer.Option(
            True, "--wait/--no-wait", help="Fuse now and wait (default), or only queue for `mrec worker`."
        ),
        server: str | None = typer.Option(
            None, "--server", help="Upload the files to the mrec at this URL instead of the local data directory."
        ),
        token: str | None = typer.Option(
            None,
            "--token",
            envvar="MREC_TOKEN",
            help="With --server: an API token (`mrec tokens create`), or $MREC_TOKEN.",
        ),
    ) -> None:
        """Store flash dumps (deduplicated by SHA-256) and fuse them, with progress bars.

        Exit 0 when every dump is stored (or already was) and fused; 3 when any file is not a readable dump or its fusion failed; 4 when a file does not exist; 5 when the data directory or the serial port cannot be opened. The other files are still processed.
        """
        from backend.exits import EXIT_USAGE, fail, refusals

        if bool(files) == bool(serial_port):
            raise fail("give dump files, or --serial PORT", EXIT_USAGE)
        if watch and not serial_port:
            raise fail("--watch goes with --serial", EXIT_USAGE)
        if server or token:
            if not (server and token) or serial_port:
                raise fail("--server URL and --token TOKEN go together, with dump files", EXIT_USAGE)
            from backend.commands._remote import upload_files

            raise typer.Exit(upload_files(server, token, files, wait))
        application = open_application(settings_from(data_dir), ctx)
        try:
            with refusals():
                code = _ingest(application, Actor.cli(), files, serial_port, baud, watch, wait)
        finally:
            application.close()
        raise typer.Exit(code)


def _ingest(application, actor: Actor, files, serial_port, baud: int, watch: bool, wait: bool) -> int:
    """Store (and with `wait`, fuse) the files or the boards downloaded from the port; the exit code."""
    from rich.console import Console
    from rich.progress import BarColumn, DownloadColumn, Progress, TextColumn

    from backend.errors import ServiceError
    from backend.exits import EXIT_BAD_INPUT, EXIT_IO, EXIT_NOT_FOUND, exit_code_for, fail
    from backend.usecases import dumps

    console = Console(stderr=True, soft_wrap=True)
    code = 0
    jobs: dict[int, str] = {}
    if serial_port:
        for name, res in _download(application, actor, serial_port, baud, watch, console, fail, EXIT_IO):
            job_id, c = _report(console, name, res, EXIT_BAD_INPUT)
            code = code or c
            if job_id is None:
                continue
            if wait:
                code = _fuse_and_wait(application, actor, {job_id: name}, EXIT_BAD_INPUT, console) or code
            else:
                typer.echo(f"{name}: queued as job {job_id}")
    else:
        with Progress(TextColumn("{task.description}"), BarColumn(), DownloadColumn(), console=console) as bar:
            for path in files:
                if path.is_dir():
                    _error(bar.console, f"{path}: is a directory (give the dump files in it, e.g. {path}/*.bin)")
                    code = EXIT_BAD_INPUT
                    continue
                if not path.is_file():
                    _error(bar.console, f"{path}: no such file")
                    code = code or EXIT_NOT_FOUND
                    continue
                task = bar.add_task(f"storing {path.name}", total=path.stat().st_size)
                try:
                    res = dumps.accept_file(application, actor, path, progress=lambda n, t=task: bar.advance(t, n))
                except ServiceError as exc:
                    if exc.status == 403:
                        raise
                    what = "rejected: " if exc.status == 422 else ""
                    _error(bar.console, f"{path.name}: {what}{exc.message}")
                    code = exit_code_for(exc) if code in (0, EXIT_NOT_FOUND) else code
                    continue
                except OSError as exc:
                    _error(bar.console, f"{path}: {exc.strerror or exc}")
                    code = code or EXIT_IO
                    continue
                job_id, c = _report(bar.console, path.name, res, EXIT_BAD_INPUT)
                code = code or c
                if job_id is not None:
                    jobs[job_id] = path.name

    if jobs and wait:
        code = _fuse_and_wait(application, actor, jobs, EXIT_BAD_INPUT, console) or code
    elif jobs:
        for job_id, name in jobs.items():
            typer.echo(f"{name}: queued as job {job_id}")
    return code
