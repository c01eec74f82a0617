"""`mrec ingest`, `mrec export` and `mrec demo` as a person runs them: real processes, exit codes."""

from __future__ import annotations

import csv
import io
import json
import re
import signal
import subprocess
import time

import httpx
import pytest
from backend_testkit import REPO, free_port, make_dump
from server_testkit import mrec_cmd, stop_process

from backend.commands.demo import BENCH_BOARD_SERIAL
from backend.store import connect


def run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """`mrec ARGS` as its own process, as a person runs it."""
    return subprocess.run(mrec_cmd(*args), cwd=REPO, capture_output=True, text=True, timeout=timeout)


def run_here(*args: str):
    """The same command in this process (typer's runner): same code, no interpreter start-up."""
    from typer.testing import CliRunner

    from backend.cli import app

    return CliRunner().invoke(app, list(args), catch_exceptions=False)


def test_ingest_files_then_export(tmp_path, data_dir):
    good = tmp_path / "box.bin"
    good.write_bytes(make_dump(serial=5001, segments=(300, 200)))
    text = tmp_path / "notes.txt"
    text.write_text("not a dump\n" * 100)
    r = run("ingest", str(good), str(text), str(tmp_path / "missing.bin"), "--data-dir", str(data_dir))
    assert r.returncode == 3, r.stderr  # the text file; the good one is still stored and fused
    said = " ".join(r.stderr.split())
    assert "notes.txt: rejected: not a flash dump" in said and "missing.bin: no such file" in said
    assert "box.bin: dump 1, recordings [1, 2]" in said
    db = connect(data_dir / "mrec.db")
    assert db.execute("SELECT COUNT(*), SUM(n_samples) FROM recordings").fetchone() == (2, 500)
    assert db.execute("SELECT source, filename FROM dumps").fetchall() == [("upload", "box.bin")]

    again = run_here("ingest", str(good), "--data-dir", str(data_dir))
    assert again.exit_code == 0 and "box.bin: already stored as dump 1" in " ".join(again.output.split())
    assert db.execute("SELECT COUNT(*) FROM dumps").fetchone()[0] == 1

    out = tmp_path / "rec1.csv"
    r = run(
        "export", "1", "--format", "csv", "-o", str(out), "--fields", "roll_deg,speed_mps", "--data-dir", str(data_dir)
    )
    assert r.returncode == 0, r.stderr
    rows = list(csv.reader(io.StringIO(out.read_text())))
    assert rows[0] == ["t_s", "utc", "roll_deg", "speed_mps", "calibration_id"] and len(rows) == 301
    r = run_here("export", "2", "--format", "geojson", "--data-dir", str(data_dir))
    assert r.exit_code == 0 and json.loads(r.stdout)["type"] == "FeatureCollection"
    r = run_here("export", "2", "--format", "gpx", "--data-dir", str(data_dir))
    assert r.exit_code == 0 and "<gpx" in r.stdout
    missing = run_here("export", "99", "--data-dir", str(data_dir))
    assert missing.exit_code == 4 and f"no recording 99 in {data_dir.resolve()}" in missing.output
    assert run_here("export", "1", "--fields", "nope", "--data-dir", str(data_dir)).exit_code == 3


def test_ingest_only_missing_file_is_exit_4_and_no_args_is_usage(data_dir):
    assert run_here("ingest", "/nonexistent/dump.bin", "--data-dir", str(data_dir)).exit_code == 4
    assert run_here("ingest", "--data-dir", str(data_dir)).exit_code == 2


def test_ingest_no_wait_queues_for_a_worker(tmp_path, data_dir):
    f = tmp_path / "d.bin"
    f.write_bytes(make_dump(serial=5002, segments=(200,)))
    r = run_here("ingest", str(f), "--no-wait", "--data-dir", str(data_dir))
    assert r.exit_code == 0 and "queued as job 1" in r.stdout
    db = connect(data_dir / "mrec.db")
    assert db.execute("SELECT state FROM jobs").fetchone()[0] == "queued"
    assert run("worker", "--once", "--data-dir", str(data_dir)).returncode == 0
    assert db.execute("SELECT state FROM jobs").fetchone()[0] == "done"


@pytest.mark.slow
def test_demo_starts_everything_and_stops_cleanly(tmp_path):
    """The newcomer's command: dashboard, workers, simulated board, a dump of each scenario."""
    demo_dir = tmp_path / "demo"
    port = free_port()
    proc = subprocess.Popen(
        mrec_cmd(
            "demo", "--data-dir", str(demo_dir), "--port", str(port), "--workers", "1", "--duration-scale", "0.05"
        ),
        cwd=REPO,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = None
        for line in proc.stdout:
            if "open http://" in line:
                url = line.split("open ", 1)[1].split()[0]
                break
        base = f"http://127.0.0.1:{port}/"
        assert url.startswith(base + "api/session/link/"), url  # a one-time sign-in link
        with httpx.Client(base_url=base, timeout=30) as c:
            assert c.get("/api/dumps").status_code == 401  # not signed in yet
            assert c.get(url).status_code == 303  # the link signs in (its cookie kept by the client)
            assert c.get(url).status_code == 401  # once
            deadline = time.monotonic() + 600
            while time.monotonic() < deadline:
                dumps = c.get("/api/dumps").json()
                if len(dumps) == 4 and all(d["status"] in ("ready", "failed") for d in dumps):
                    break
                time.sleep(0.5)
            assert sorted(d["filename"] for d in dumps) == [
                "aircraft.bin",
                "calibration-cube.bin",
                "car-figure8.bin",
                "storage-box.bin",
            ]
            assert all(d["status"] == "ready" for d in dumps), dumps
            assert len(c.get("/api/recordings").json()) >= 4
            boards = c.get("/api/boards").json()
            assert sorted(b["name"] for b in boards) == [
                "bench board (cube session)",
                "storage box A",
                "survey aircraft",
                "test car",
            ]
            assert all(b["calibration_version"] == 1 for b in boards), boards  # each board's own cube session
            health = c.get("/api/health").json()
            # the live board, and the bench board the calibration wizard is tried on
            assert health["serial_ports"] == [str(demo_dir.resolve() / t) for t in ("board-tty", "bench-tty")]
            assert (demo_dir / "board-tty").exists() and (demo_dir / "bench-tty").exists()
            assert c.get("/").status_code == 200
            proc.stdin.write("pose -z\n")  # typed into the demo's terminal: a move of the bench board
            proc.stdin.flush()
            r = run("board", "--port", str(demo_dir / "bench-tty"), "--json")
            assert r.returncode == 0, r.stderr
            assert json.loads(r.stdout)["board_serial"] == BENCH_BOARD_SERIAL
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(60)
    assert proc.returncode == 0
    said = proc.stderr.read()
    assert f"bench board {BENCH_BOARD_SERIAL} on " in said and "press Calibrate" in said
    assert "pose -z: queued" in said, said[-2000:]  # the bench board took the move
    assert not (demo_dir / "board-tty").exists() and not (demo_dir / "bench-tty").exists()  # stopped with the demo
    # A second run empties the demo directory it made, and refuses any other.
    other = tmp_path / "precious"
    other.mkdir()
    (other / "thesis.txt").write_text("keep me")
    r = run_here("demo", "--data-dir", str(other), "--port", str(free_port()))
    assert r.exit_code == 3 and (other / "thesis.txt").exists()


def test_ingest_serial_downloads_a_boards_flash_into_the_store(tmp_path, data_dir):
    """`mrec ingest --serial`: the flash of a simulated board on a real pty, stored raw and fused."""
    import hashlib

    from simulator.pty_board import start_pty_board

    board = start_pty_board(
        "car-figure8",
        3,
        link_path=tmp_path / "tty-board",
        baud=0,
        board_serial=5100,
        register=False,
        duration_scale=0.2,
    )
    try:
        assert board.wait_image(120)
        image = board.flash_image()
        r = run("ingest", "--serial", str(tmp_path / "tty-board"), "--data-dir", str(data_dir), timeout=600)
    finally:
        board.stop()
    assert r.returncode == 0, r.stderr
    db = connect(data_dir / "mrec.db")
    row = db.execute("SELECT sha256, source, status, filename FROM dumps").fetchone()
    assert row[0] == hashlib.sha256(image).hexdigest()  # the bytes exactly as on the board's chip
    assert row[1:3] == ("serial", "ready")
    assert re.fullmatch(r"board-5100-flash-\d{8}T\d{6}Z\.bin", row[3]), "named as the live page's download names it"
    assert (
        db.execute(
            "SELECT COUNT(*) FROM recordings r JOIN boards b ON b.id = r.board_id WHERE b.serial = 5100"
        ).fetchone()[0]
        >= 1
    )


def test_serve_on_a_busy_port_is_exit_5(data_dir):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        r = run_here("serve", "--port", str(s.getsockname()[1]), "--workers", "0", "--data-dir", str(data_dir))
    assert r.exit_code == 5 and "try --port" in r.output


def test_calibrate_install_goes_through_the_same_use_case_as_the_api(tmp_path, data_dir, settings):
    """`mrec calibrate --install`: the fit from a simulated cube session becomes the board's
    current calibration, versioned and with its dumps queued, as `PUT .../calibration` does."""
    from server_testkit import ServerThread

    from simulator import simulate

    serial = 5300
    box = tmp_path / "box.bin"
    box.write_bytes(make_dump(serial=serial, segments=(200,)))
    assert run_here("ingest", str(box), "--data-dir", str(data_dir)).exit_code == 0  # stored and fused
    cube = tmp_path / "cube.bin"
    cube.write_bytes(simulate("calibration-cube", seed=7, board_serial=serial).image())
    r = run_here("calibrate", str(cube), "--install", "--data-dir", str(data_dir))
    assert r.exit_code == 0, r.output
    assert f"board {serial}: calibration version 1 installed" in r.output and "1 dump(s) queued" in r.output
    assert run_here("calibrate", str(cube), "--data-dir", str(data_dir)).exit_code == 2, "--out or --install"
    with ServerThread(settings) as srv, srv.client() as c:
        (installed,) = c.get(f"/api/boards/{serial}/calibrations").json()
        assert installed["version"] == 1 and installed["note"] == "mrec calibrate cube.bin"
        assert installed["calibration"]["board_serial"] == serial and installed["calibration"]["version"] == 1
        assert [j["reason"] for j in c.get("/api/jobs").json()] == ["calibration", "upload"]
        again = c.put(f"/api/boards/{serial}/calibration", json=installed["calibration"], params={"note": "again"})
        assert again.status_code == 200, again.text
        assert again.json()["calibration"]["version"] == 2  # the same versioning, from the API
        assert c.get(f"/api/boards/{serial}").json()["calibration_version"] == 2


def test_the_demos_live_board_is_not_the_simulators_default_board(tmp_path):
    """Issue 15 item 16: a user's first `mrec simulate` upload must not merge into the demo's live board."""
    from backend.commands.demo import LIVE_BOARD_SERIAL, start_board
    from simulator import DEFAULT_BOARD_SERIAL

    proc, port = start_board(tmp_path)
    try:
        r = run("board", "--port", port, "--json")
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["board_serial"] == LIVE_BOARD_SERIAL != DEFAULT_BOARD_SERIAL
    finally:
        stop_process(proc)
