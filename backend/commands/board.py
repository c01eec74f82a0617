"""`mrec board`: run a simulated board on a pseudo-terminal, or talk to a board on a port."""

from __future__ import annotations

import json
import signal
import sys
import threading
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    @app.command()
    def board(
        pty: bool = typer.Option(
            False, "--pty", help="Start a simulated board on a pseudo-terminal and serve it until Ctrl-C."
        ),
        scenario: str = typer.Option("transport", "--scenario", "-s", help="Simulated board's scenario (with --pty)."),
        seed: int = typer.Option(0, "--seed", help="Simulation seed (with --pty)."),
        board_serial: int | None = typer.Option(None, "--board-serial", help="Serial number of the simulated board."),
        link: Path | None = typer.Option(
            None, "--link", help="Stable port path (a symlink to the pty) to create (with --pty)."
        ),
        image: Path | None = typer.Option(
            None,
            "--image",
            help="With --pty: serve this flash image (a dump file) instead of a simulation; no live data.",
        ),
        port: str | None = typer.Option(
            None, "--port", "-p", help="Query the board on this port or pyserial URL: identity and status."
        ),
        baud: int = typer.Option(
            115200, "--baud", "-b", help="Baud rate (with --pty: the rate the board paces its output at; 0 = unpaced)."
        ),
        list_ports: bool = typer.Option(
            False, "--list", help="List serial ports: the system's, configured and simulated ones."
        ),
        as_json: bool = typer.Option(False, "--json", help="Machine-readable output for --port and --list."),
        posed: bool = typer.Option(
            False,
            "--posed",
            help="With --pty: a bench board posed and turned by commands on stdin "
            "(pose +x [TILT_DEG], turn z [RATE_DPS] [TURNS], shake [S], tumble [S]).",
        ),
    ) -> None:
        """A board on a serial port. With --pty the first line printed is the port path to open.
        Exit 3 for an unknown scenario or an image that is not whole pages, 4 for a missing
        image, 5 when a port cannot be opened or created."""
        from backend.exits import EXIT_BAD_INPUT, EXIT_IO, EXIT_NOT_FOUND, EXIT_USAGE, fail

        if sum([pty, port is not None, list_ports]) != 1:
            raise fail("give one of --pty, --port PORT or --list", EXIT_USAGE)
        if list_ports:
            _list(as_json)
        elif port is not None:
            _query(port, baud, as_json, fail, EXIT_IO)
        else:
            source = None
            if image is not None:
                source = _image_board(image, board_serial, fail, EXIT_BAD_INPUT, EXIT_NOT_FOUND)
                scenario = f"image {image.name}"
            elif posed:
                from simulator.bench import BenchBoard

                source = BenchBoard(board_serial, seed=seed)
                scenario = "bench board, posed from stdin"
            _serve(scenario, seed, board_serial, link, baud, fail, EXIT_BAD_INPUT, EXIT_IO, source)


def _list(as_json: bool) -> None:
    from ingest.ports import list_serial_ports

    found = list_serial_ports()
    if as_json:
        typer.echo(json.dumps([p.as_dict() for p in found], indent=2))
        return
    for p in found:
        typer.echo(f"{p.device}\t{p.source}\t{p.description}{'' if p.available else ' (missing)'}")


def _query(port: str, baud: int, as_json: bool, fail, exit_io: int) -> None:
    from ingest.serial_link import BoardLink, LinkError

    try:
        with BoardLink(port, baud, reconnect=False, queue_size=0).open(timeout=3.0) as link:
            ident, status = link.identity(), link.status()
    except LinkError as exc:
        raise fail(str(exc), exit_io) from None
    info = {
        "port": port,
        "board_serial": ident.board_serial,
        "model": ident.model,
        "firmware": f"{ident.firmware_major}.{ident.firmware_minor}",
        "protocol_version": ident.protocol_version,
        "format_version": ident.format_version,
        "page_size": ident.page_size,
        "page_count": ident.page_count,
        "streaming": status.streaming,
        "stream_rate_hz": status.stream_rate_hz,
        "gps_fix": status.gps_fix,
        "gps_sats": status.gps_sats,
        "clock_utc_ms": status.utc_ms,
        "pages_used": status.pages_used,
        "uptime_s": status.uptime_s,
    }
    if as_json:
        typer.echo(json.dumps(info, indent=2))
    else:
        for k, v in info.items():
            typer.echo(f"{k}: {v}")


def _image_board(path: Path, board_serial, fail, exit_bad_input: int, exit_not_found: int):
    """An ImageBoard for a dump file; its serial from the first intact page unless given."""
    from ingest import flash
    from simulator.pty_board import ImageBoard

    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise fail(f"no such image: {path}", exit_not_found) from None
    except OSError as exc:
        raise fail(f"cannot read {path}: {exc}", exit_bad_input) from None
    if board_serial is None:
        board_serial = 0
        for k in range(min(len(data) // flash.PAGE_SIZE, flash.N_PAGES)):
            info = flash.parse_page(data[k * flash.PAGE_SIZE : (k + 1) * flash.PAGE_SIZE], decode=False)
            if info.board_serial is not None:
                board_serial = info.board_serial
                break
    try:
        return ImageBoard(data, board_serial, page_size=flash.PAGE_SIZE)
    except ValueError as exc:
        raise fail(f"{path}: {exc}", exit_bad_input) from None


def _serve(scenario, seed, board_serial, link, baud, fail, exit_bad_input, exit_io, source=None) -> None:
    from simulator.pty_board import start_pty_board

    # Ctrl-C (SIGINT) and SIGTERM stop the board in every state, from before the pty exists.
    # Both are handled explicitly: a process started with SIGINT ignored (as a shell without
    # job control starts a background job, and so CI's test runner's children) would never
    # see a KeyboardInterrupt.
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            board = start_pty_board(scenario, seed, link_path=link, baud=baud, board_serial=board_serial, board=source)
        except (KeyError, ValueError) as exc:
            raise fail(f"cannot simulate scenario {scenario!r}: {exc}", exit_bad_input) from None
        except OSError as exc:
            raise fail(f"cannot create the pty board: {exc}", exit_io) from None
        try:
            typer.echo(board.port_path)
            sys.stdout.flush()
            ident = board.identity
            typer.echo(
                f"simulated board {ident.board_serial} ({scenario}, seed {seed}) on {board.port_path} -> {board.pts_path}, "
                f"{'unpaced' if not baud else f'{baud} baud'}; Ctrl-C to stop",
                err=True,
            )

            def announce_flash() -> None:
                if board.wait_image():
                    note = (
                        f"flash image ready ({board.identity.page_count} pages)"
                        if board.image_error is None
                        else (f"no flash image: {board.image_error}")
                    )
                    typer.echo(f"simulated board {ident.board_serial}: {note}", err=True)

            threading.Thread(target=announce_flash, daemon=True).start()
            if hasattr(board.board, "pose"):
                threading.Thread(target=_read_poses, args=(board.board,), daemon=True).start()
            while not stop.wait(0.5):
                pass
        finally:
            board.stop()
            typer.echo("board stopped", err=True)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _read_poses(bench) -> None:
    """Commands for a bench board, one a line on stdin; each answered on stderr."""
    moves = {
        "pose": lambda a: bench.pose(a[0] if a else "+z", tilt_deg=float(a[1]) if len(a) > 1 else 0.0),
        "turn": lambda a: bench.turn(
            a[0] if a else "z", rate_dps=float(a[1]) if len(a) > 1 else 90.0, turns=float(a[2]) if len(a) > 2 else 1.0
        ),
        "shake": lambda a: bench.shake(float(a[0]) if a else 3.0),
        "tumble": lambda a: bench.tumble(float(a[0]) if a else 30.0),
    }
    for line in sys.stdin:
        words = line.split()
        if not words:
            continue
        move = moves.get(words[0].lower())
        if move is None:
            typer.echo(f"unknown command {words[0]!r}: pose, turn, shake or tumble", err=True)
            continue
        try:
            until = move(words[1:])
        except ValueError as exc:
            typer.echo(f"{line.strip()}: {exc}", err=True)
            continue
        typer.echo(f"{line.strip()}: queued, done at stream time {until:.1f} s", err=True)
