"""The fusion worker as its own process: end to end, SIGKILL mid-job, reprocessing, failures."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
from backend_testkit import make_dump, upload, wait_job

from backend.store import connect
from backend.store.db import write_txn


def _counts(db, dump_id: int) -> tuple[int, int, int]:
    recs = db.execute(
        "SELECT COUNT(*), COALESCE(SUM(n_samples), 0) FROM recordings WHERE dump_id = ?", [dump_id]
    ).fetchone()
    rows = db.execute(
        "SELECT COALESCE(SUM(s.n), 0) FROM samples s JOIN recordings r ON r.id = s.recording_id WHERE r.dump_id = ?",
        [dump_id],
    ).fetchone()[0]
    return recs[0], recs[1], rows


def test_upload_to_ready_with_a_real_worker(client, spawn_worker, settings):
    spawn_worker()
    r = upload(client, make_dump(serial=3001, segments=(400, 250)))
    assert r.status_code == 201
    job = wait_job(client, r.json()["job"]["id"])
    assert job["state"] == "done", job
    assert job["percent"] == 100
    dump = client.get(f"/api/dumps/{job['dump_id']}").json()
    assert dump["status"] == "ready"
    assert len(dump["recording_ids"]) == 2
    recs = client.get("/api/recordings", params={"board": 3001}).json()
    assert sorted(r["n_samples"] for r in recs) == [250, 400]
    assert all(r["status"] == "ready" and r["trigger"] == "MOTION" for r in recs)
    db = connect(settings.db_path)
    assert _counts(db, job["dump_id"]) == (2, 650, 650)


def _until(predicate, what: str, guard_s: float = 120.0) -> None:
    """Poll `predicate` until it holds; the guard is only there to end a hung test."""
    end = time.monotonic() + guard_s
    while not predicate():
        assert time.monotonic() < end, f"not seen within {guard_s} s: {what}"
        time.sleep(0.01)


def _hold_mid_job(db, job_id: int, worker) -> str:
    """Take the database's write lock once `worker` has claimed the job, and keep it (the caller
    rolls back): the worker can make no further write (progress, results), so it is certainly
    held between claim and done. The job's lease owner."""
    while True:
        db.conn.execute("BEGIN IMMEDIATE")
        state, owner = db.execute("SELECT state, lease_owner FROM jobs WHERE id = ?", [job_id]).fetchone()
        if state == "running":
            return owner
        db.conn.execute("ROLLBACK")
        assert state == "queued", "the worker finished before the test could hold it mid-job"
        assert worker.proc.poll() is None, worker.stop()
        time.sleep(0.005)


def test_progress_is_pushed_while_the_job_runs(client, spawn_worker, settings):
    """The event stream shows the job moving through its stages, not only its end.

    The worker is held mid-job (the test holds the database's write lock once the job is
    claimed) until the stream has reported it running, so a fast job on a slow poll cannot
    go from queued to done between two polls."""
    r = upload(client, make_dump(serial=3002, segments=(3000,)))
    job_id = r.json()["job"]["id"]
    states = []

    def follow():
        with client.stream("GET", f"/api/jobs/{job_id}/events", timeout=120) as resp:
            event = None
            for line in resp.iter_lines():
                if line.startswith("event: "):
                    event = line[7:]
                elif line.startswith("data: ") and event == "job":
                    states.append(json.loads(line[6:]))
                elif event == "end":
                    return

    t = threading.Thread(target=follow)
    t.start()
    _until(lambda: states, "the stream's first event")  # sent before any worker exists
    db = connect(settings.db_path)
    worker = spawn_worker()
    _hold_mid_job(db, job_id, worker)
    try:
        _until(lambda: any(s["state"] == "running" for s in states), "the running state on the stream", 20.0)
    finally:
        db.conn.execute("ROLLBACK")
    t.join(120)
    assert states[0]["state"] == "queued"
    assert states[-1]["state"] == "done"
    assert {"queued", "running", "done"} <= {s["state"] for s in states}
    percents = [s["percent"] for s in states]
    assert percents == sorted(percents)


def test_sigkill_mid_job_then_another_worker_finishes_it(client, spawn_worker, settings):
    """Kill a real worker while it holds a job; after the lease expires the job is taken
    again and its results are complete, with no duplicate rows."""
    r = upload(client, make_dump(serial=3003, segments=(1200, 800, 400)))
    job_id, dump_id = r.json()["job"]["id"], r.json()["dump"]["id"]
    db = connect(settings.db_path)
    victim = spawn_worker("--lease", "1.5")
    # Hold the database's write lock while the worker is mid-job: it can make no further
    # write (progress, results), so it is certainly killed between claim and done.
    owner = _hold_mid_job(db, job_id, victim)
    victim.kill()
    db.conn.execute("ROLLBACK")
    assert victim.proc.returncode == -9
    row = db.execute("SELECT state, attempts, lease_owner FROM jobs WHERE id = ?", [job_id]).fetchone()
    assert row == ("running", 1, owner)  # still claimed by the dead worker
    assert _counts(db, dump_id)[0] == 0

    spawn_worker("--lease", "1.5")
    job = wait_job(client, job_id)
    assert job["state"] == "done", job
    assert job["attempts"] == 2
    assert _counts(db, dump_id) == (3, 2400, 2400)
    dup = db.execute(
        "SELECT recording_id, first_index, COUNT(*) FROM samples GROUP BY recording_id, first_index HAVING COUNT(*) > 1"
    ).fetchall()
    assert dup == []


def test_two_workers_share_the_queue_without_doing_a_job_twice(client, spawn_worker, settings):
    ids = [upload(client, make_dump(serial=3100 + i, segments=(300,), seed=i)).json()["job"]["id"] for i in range(4)]
    spawn_worker()
    spawn_worker()
    jobs = [wait_job(client, j) for j in ids]
    assert all(j["state"] == "done" and j["attempts"] == 1 for j in jobs)
    db = connect(settings.db_path)
    assert db.execute("SELECT COUNT(*), SUM(n_samples) FROM recordings").fetchone() == (4, 1200)


def test_new_calibration_reprocesses_and_replaces_results_atomically(client, spawn_worker, settings):
    from fusion.calibration import Calibration

    spawn_worker()
    r = upload(client, make_dump(serial=3004, segments=(2000, 1000))).json()
    first = wait_job(client, r["job"]["id"])
    rec_ids = first["result"]["recording_ids"]
    before = client.get(f"/api/recordings/{rec_ids[0]}/series", params={"fields": "pitch_deg"}).json()

    db = connect(settings.db_path)
    seen: list[tuple] = []
    stop = threading.Event()

    def reader():  # a reader sees either the old results or the new ones, never a mix
        rdb = connect(settings.db_path)
        while not stop.is_set():
            rdb.conn.execute("BEGIN")
            seen.append(
                _counts(rdb, r["dump"]["id"])
                + tuple(
                    x[0]
                    for x in rdb.execute(
                        "SELECT calibration_id FROM recordings WHERE dump_id = ? ORDER BY id", [r["dump"]["id"]]
                    )
                )
            )
            rdb.conn.execute("COMMIT")
            time.sleep(0.002)

    doc = json.loads(Calibration(board_serial=3004).to_json())
    doc["acc"]["E"] = [0.17, 0.0, 0.0]  # an X offset of 0.17 m/s^2: about 1 degree of pitch
    t = threading.Thread(target=reader, daemon=True)
    t.start()
    try:
        put = client.put("/api/boards/3004/calibration", json=doc, params={"note": "bench"})
        assert put.status_code == 200, put.text
        body = put.json()
        assert body["calibration"]["version"] == 1
        assert body["calibration"]["calibration"]["version"] == 1
        assert len(body["reprocess_job_ids"]) == 1
        again = wait_job(client, body["reprocess_job_ids"][0])
    finally:
        stop.set()
        t.join()
    assert again["state"] == "done"
    assert again["result"]["recording_ids"] == rec_ids  # stable ids: shared links survive
    assert again["result"]["calibration_version"] == 1
    assert {s[:3] for s in seen} == {(2, 3000, 3000)}
    cal_ids = {s[3:] for s in seen}
    assert cal_ids <= {(None, None), (body["calibration"]["id"],) * 2}
    after = client.get(f"/api/recordings/{rec_ids[0]}/series", params={"fields": "pitch_deg"}).json()
    assert after["n"] == before["n"]
    shift = abs(
        np.nanmedian(np.array(after["series"]["pitch_deg"], float))
        - np.nanmedian(np.array(before["series"]["pitch_deg"], float))
    )
    assert 0.3 < shift < 3.0
    assert len(client.get("/api/boards/3004/calibrations").json()) == 1
    assert client.get("/api/boards").json()[0]["calibration_version"] == 1
    assert (
        db.execute("SELECT calibration_id FROM recordings WHERE id = ?", [rec_ids[0]]).fetchone()[0]
        == body["calibration"]["id"]
    )


def test_a_failing_job_records_its_message(client, spawn_worker, settings):
    r = upload(client, make_dump(serial=3005, segments=(200,))).json()
    db = connect(settings.db_path)
    with write_txn(db):  # no worker yet: make the job fail by losing the dump's file
        path = settings.data_dir / db.execute("SELECT path FROM dumps WHERE id = ?", [r["dump"]["id"]]).fetchone()[0]
        path.chmod(0o644)
        path.unlink()
    spawn_worker()
    job = wait_job(client, r["job"]["id"])
    assert job["state"] == "failed"
    assert "FileNotFoundError" in job["error"]
    assert client.get(f"/api/dumps/{r['dump']['id']}").json()["status"] == "failed"
    assert client.get("/api/health").json()["ok"] is True


def test_a_dump_with_two_boards_segments_files_each_under_its_own_board(client, settings):
    """A flash chip moved from one board to another holds both boards' segments."""
    from backend_testkit import make_segment, process_queue

    from ingest.flash import FlashWriter

    page = 528  # docs/recorder-format.md
    first = FlashWriter(6001)
    first.write_segment(make_segment(0, 300, start_tick=100))
    image = bytearray(first.image())
    second = FlashWriter(6002)
    second.write_segment(make_segment(0, 200, start_tick=5000, start_utc_ms=1_765_100_000_000))
    written = second.image().rstrip(b"\xff")
    written += b"\xff" * (-len(written) % page)
    at = -(-len(image.rstrip(b"\xff")) // page) * page  # the first erased page after board 6001's
    image[at : at + len(written)] = written
    r = upload(client, bytes(image))
    assert r.status_code == 201, r.text
    assert process_queue(settings) == 1
    recs = client.get("/api/recordings").json()
    assert sorted((x["board_serial"], x["n_samples"]) for x in recs) == [(6001, 300), (6002, 200)]
