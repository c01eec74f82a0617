"""Failures that must not turn into 500s, stalls or lost disk (issue 10 section 3; issue 15 item
23): a real `mrec serve` with its workers, a real server in this process, real sockets, and a
real full disk (a small tmpfs, where the machine lets us mount one)."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import httpx
import pytest
from backend_testkit import REPO, free_port, make_dump, upload
from server_testkit import ServerThread, admin_session, mrec_cmd, stop_process

from backend.settings import load_settings
from backend.store import connect

PATIENCE_S = 300.0  # how long a loaded machine may take to start a server or a worker; not a timing check


def _until(what: str, check, patience_s: float = PATIENCE_S):
    deadline = time.monotonic() + patience_s
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"never happened: {what}")


def _time_wait_on(port: int) -> None:
    """Leave a connection in TIME_WAIT on 127.0.0.1:port, as a server that closed first does."""
    with socket.socket() as listener:
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind(("127.0.0.1", port))
        listener.listen()
        client = socket.create_connection(("127.0.0.1", port))
        accepted, _ = listener.accept()
        accepted.close()  # the server side closes first: its end goes to TIME_WAIT
        client.recv(1)
        client.close()
    with socket.socket() as probe, pytest.raises(OSError):  # a bind without SO_REUSEADDR is refused now
        probe.bind(("127.0.0.1", port))


def _health(client: httpx.Client) -> dict | None:
    try:
        return client.get("/api/health").json()
    except httpx.HTTPError:
        return None


def test_serve_starts_on_a_port_in_time_wait_cleans_tmp_and_restarts_a_killed_worker(tmp_path, data_dir):
    port = free_port()
    _time_wait_on(port)
    tmp = data_dir / "tmp"
    tmp.mkdir()
    (tmp / "upload-crashed.part").write_bytes(b"half an upload" * 1000)  # a killed server's leftover
    in_flight = tmp / "upload-inflight.part"
    with open(in_flight, "wb") as writer:
        fcntl.flock(writer.fileno(), fcntl.LOCK_EX)  # another process is still writing this one
        proc = subprocess.Popen(
            mrec_cmd("serve", "--port", str(port), "--workers", "1", "--data-dir", str(data_dir)),
            cwd=REPO,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            cookies = admin_session(load_settings(data_dir))  # the kit's admin, made as the CLI would
            with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30, cookies=cookies) as c:
                first = _until(
                    "the server answers",
                    lambda: (
                        proc.poll() is None
                        and _health(c)
                        or (proc.poll() is not None and pytest.fail(proc.stderr.read()))
                    ),
                )
                assert first["ok"] is True and first["disk_free_bytes"] > 0 and first["queued_jobs"] == 0
                assert not (tmp / "upload-crashed.part").exists() and in_flight.exists()
                ready = _until("a worker is ready", lambda: (h := _health(c)) and h["workers_ready"] == 1 and h)
                (worker,) = ready["workers"]
                assert worker["state"] == "ready" and ready["warnings"] == []
                os.kill(worker["pid"], signal.SIGKILL)
                again = _until(
                    "a new worker is ready",
                    lambda: (
                        (h := _health(c))
                        and [w for w in h["workers"] if w["state"] == "ready" and w["pid"] != worker["pid"]]
                    ),
                )
                assert len(again) == 1
                r = upload(c, make_dump(serial=4601, segments=(200,)))
                assert r.status_code == 201
                job = r.json()["job"]["id"]
                _until("the new worker fuses", lambda: c.get(f"/api/jobs/{job}").json()["state"] == "done")
        finally:
            code = stop_process(proc)
    assert code == 0, proc.stderr.read()


def test_a_stalled_upload_is_dropped_and_keeps_nothing(settings):
    with ServerThread(replace(settings, upload_idle_s=1.0)) as srv:
        boundary = "stall"
        head = (f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="d.bin"\r\n\r\n').encode()
        with socket.create_connection(("127.0.0.1", srv.port)) as s:
            s.sendall(
                f"POST /api/dumps HTTP/1.1\r\nHost: 127.0.0.1\r\nCookie: {srv.ws_headers['Cookie']}\r\n"
                f"Content-Type: multipart/form-data; boundary={boundary}\r\nContent-Length: 5000000\r\n\r\n".encode()
                + head
                + b"\x00" * 50_000
            )
            answer = b""
            s.settimeout(120)  # a guard against a hang only
            while b"upload_stalled" not in answer:  # the head and the body may come in two reads
                chunk = s.recv(65536)
                if not chunk:
                    break
                answer += chunk
            head, _, body = answer.partition(b"\r\n\r\n")
            length = re.search(rb"(?im)^content-length: *(\d+)", head)
            assert length, head
            while len(body) < int(length.group(1)):
                chunk = s.recv(65536)
                if not chunk:
                    break
                body += chunk
        assert answer.startswith(b"HTTP/1.1 408"), answer[:200]
        assert json.loads(body)["error"]["code"] == "upload_stalled", body
        assert list(settings.tmp_dir.iterdir()) == []
        with srv.client() as c:
            assert c.get("/api/dumps").json() == []


@pytest.mark.parametrize("start, code", [(b"PK\x03\x04", "not_a_dump"), (b"", "wrong_size")])
def test_a_file_larger_than_the_chip_is_refused_without_being_kept(client, settings, start, code):
    big = start + os.urandom(6 * 2**20)  # 6 MB: larger than the 4.3 MB chip, well under the upload limit
    r = upload(client, big, "big.bin")
    assert r.status_code == 422 and r.json()["error"]["code"] == code, r.text
    assert "chip" in r.json()["error"]["message"] or "ZIP" in r.json()["error"]["message"]
    assert client.get("/api/dumps/rejected").json() == []
    assert list(settings.tmp_dir.iterdir()) == [] and not list(settings.rejected_dir.rglob("*.bin"))


def test_rejected_uploads_are_bounded_in_size_and_age(settings):
    small = replace(settings, rejected_max_bytes=25_000, rejected_max_age_days=1.0)
    with ServerThread(small) as srv, srv.client() as c:
        for i in range(3):  # three different 10 kB text files: only the newest two fit
            assert upload(c, (f"not a dump {i}\n" * 800).encode(), f"notes-{i}.txt").status_code == 422
        kept = c.get("/api/dumps/rejected").json()
        assert sorted(r["filename"] for r in kept) == ["notes-1.txt", "notes-2.txt"]
        assert len(list(small.rejected_dir.rglob("*.bin"))) == 2
        db = connect(small.db_path)
        db.execute(
            "UPDATE rejected_uploads SET last_received_at = '2000-01-01T00:00:00.000Z' WHERE filename = 'notes-1.txt'"
        )
        assert upload(c, b"another text file\n" * 100, "notes-3.txt").status_code == 422
        assert sorted(r["filename"] for r in c.get("/api/dumps/rejected").json()) == ["notes-2.txt", "notes-3.txt"]
        assert len(list(small.rejected_dir.rglob("*.bin"))) == 2


@contextlib.contextmanager
def _small_disk(path: Path, size_mb: int):
    """A tmpfs of `size_mb` at `path` (root only); skipped where the machine does not allow it."""
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_mb}m", "tmpfs", str(path)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs to fill ({r.stderr.decode().strip()}): needs root")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def _fill(disk: Path) -> Path:
    """Fill the disk to the last byte."""
    filler = disk / "filler"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    try:
        for size in (1 << 20, 4096, 1):
            with contextlib.suppress(OSError):
                while True:
                    os.write(fd, b"\xaa" * size)
    finally:
        os.close(fd)
    return filler


def test_a_full_disk_is_507_and_the_worker_waits_for_room(tmp_path, settings):
    with _small_disk(tmp_path / "disk", 40) as disk:
        small = replace(settings, data_dir=disk / "data")
        with ServerThread(small) as srv, srv.client() as c:
            dump = make_dump(serial=4602, segments=(600,))
            filler = _fill(disk)
            r = upload(c, dump)
            assert r.status_code == 507 and r.json()["error"]["code"] == "insufficient_storage", r.text
            assert "disk is full" in r.json()["error"]["message"]
            assert list(small.tmp_dir.iterdir()) == [] and c.get("/api/dumps").json() == []
            health = c.get("/api/health").json()
            assert health["ok"] is False and health["disk_free_bytes"] < small.max_upload_bytes
            assert any("disk" in w for w in health["warnings"])

            filler.unlink()
            r = upload(c, dump)
            assert r.status_code == 201, r.text
            job_id = r.json()["job"]["id"]
            filler = _fill(disk)
            log_path = tmp_path / "worker.log"  # on the test's own disk, not the full one
            with open(log_path, "w") as log_file:
                worker = subprocess.Popen(
                    mrec_cmd("worker", "--data-dir", str(small.data_dir)),
                    cwd=REPO,
                    stdout=log_file,
                    stderr=subprocess.STDOUT,
                )
            try:
                _until("the worker finds the disk full", lambda: "disk is full" in log_path.read_text())
                assert worker.poll() is None  # it did not die
                assert c.get(f"/api/jobs/{job_id}").json()["state"] in ("queued", "running")
                assert c.get(f"/api/dumps/{r.json()['dump']['id']}").json()["status"] != "failed"
                filler.unlink()
                job = _until(
                    "the job is done once there is room",
                    lambda: (j := c.get(f"/api/jobs/{job_id}").json())["state"] in ("done", "failed") and j,
                )
                assert job["state"] == "done", job
                assert job["attempts"] == 1  # the attempts the full disk stopped were not counted
                assert worker.poll() is None
                _until(
                    "the worker is ready again",
                    lambda: [w["state"] for w in c.get("/api/health").json()["workers"]] == ["ready"],
                )
            finally:
                stop_process(worker)
            log = log_path.read_text()
            assert "Traceback" not in log, log
    shutil.rmtree(tmp_path / "disk", ignore_errors=True)
