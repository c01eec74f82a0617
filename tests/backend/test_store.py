"""The store on a real SQLite file: pragmas, migrations, the live-recording calls, and one
connection per thread with nested transactions."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from backend.errors import NotFound
from backend.settings import load_settings
from backend.store import SqliteStore, open_db
from backend.store.migrations import MIGRATIONS, migrate, schema_version
from fusion.columns import FUSED_COLUMNS


def test_wal_foreign_keys_and_schema(settings):
    db = open_db(settings)
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert db.execute("PRAGMA foreign_keys").fetchone()[0] == 1
    assert schema_version(db) == len(MIGRATIONS)
    tables = set(db.table_names())
    assert {"boards", "calibrations", "dumps", "recordings", "samples", "jobs", "rejected_uploads"} <= tables
    assert set(FUSED_COLUMNS) <= {c.name for c in db["samples"].columns}
    with pytest.raises(sqlite3.IntegrityError):
        db.execute(
            "INSERT INTO recordings (board_id, source, segment_index, trigger, rate_hz, created_at, updated_at) "
            "VALUES (999, 'live', 0, 'MANUAL', 5, 'x', 'x')"
        )
    assert migrate(db) == len(MIGRATIONS)  # idempotent


def test_a_newer_database_is_refused(settings):
    db = open_db(settings)
    db.execute(f"PRAGMA user_version={len(MIGRATIONS) + 1}")
    with pytest.raises(RuntimeError, match="newer"):
        migrate(db)


def test_settings_precedence(tmp_path, monkeypatch):
    monkeypatch.setenv("MREC_DATA_DIR", str(tmp_path / "env"))
    monkeypatch.setenv("MREC_MAX_UPLOAD_BYTES", "1000")
    s = load_settings()
    assert s.data_dir == (tmp_path / "env").resolve() and s.max_upload_bytes == 1000
    assert s.host == "127.0.0.1" and s.port == 8000
    s = load_settings(tmp_path / "flag", max_upload_bytes=5)
    assert s.data_dir == (tmp_path / "flag").resolve() and s.max_upload_bytes == 5
    s.with_serial_port("/dev/ttyFAKE").save_serial_ports()
    monkeypatch.setenv("MREC_SERIAL_PORTS", "loop://")
    assert load_settings(tmp_path / "flag").serial_ports == ("/dev/ttyFAKE", "loop://")
    monkeypatch.delenv("MREC_DATA_DIR")
    monkeypatch.delenv("MREC_MAX_UPLOAD_BYTES")
    assert load_settings().max_upload_bytes == 64 * 1024 * 1024
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "settings.json").write_text("{not json")
    with pytest.raises(ValueError, match="settings.json"):
        load_settings(tmp_path / "bad")


@pytest.fixture
def store(settings):
    s = SqliteStore(settings)
    yield s
    s.close()


def test_live_recording_appends_and_finishes(store, settings):
    recs = store.recordings
    rid = recs.create_live(77, 100.0, start_utc_ms=1_765_000_000_000)
    t = np.arange(120) / 100.0
    for start in (0, 50, 100):  # batches, as the live recorder writes them
        sl = slice(start, min(120, start + 50))
        recs.append_samples(
            rid,
            {
                "t_s": t[sl],
                "utc_ms": 1_765_000_000_000 + 10 * np.arange(120)[sl],
                "roll_deg": np.sin(t[sl]),
                "speed_mps": np.full(t[sl].shape, 3.0),
            },
        )
    other = SqliteStore(settings)  # another process sees the recording grow
    try:
        mid = other.recordings.get(rid)
        assert (mid["status"], mid["n_samples"]) == ("recording", 120)
    finally:
        other.close()
    row = recs.finish_live(rid, damage={"gaps": [{"after_tick": 5, "missing_records": 3}]})
    assert row["status"] == "ready" and row["n_samples"] == 120 and row["source"] == "live"
    assert row["damage"]["gaps"][0]["missing_records"] == 3
    assert row["end_utc_ms"] == 1_765_000_000_000 + 1190
    s = recs.read_series(rid, ["roll_deg", "pitch_deg"])
    assert np.allclose(s["t_s"], t) and np.allclose(s["roll_deg"], np.sin(t), atol=1e-6)
    assert np.isnan(s["pitch_deg"]).all()
    with pytest.raises(ValueError, match="finished"):
        recs.append_samples(rid, {"t_s": [2.0]})


def test_append_checks_its_columns(store):
    recs = store.recordings
    rid = recs.create_live(78, 5.0)
    with pytest.raises(ValueError, match="not stored columns"):
        recs.append_samples(rid, {"t_s": [0.0], "rol_deg": [1.0]})
    with pytest.raises(ValueError, match="shape"):
        recs.append_samples(rid, {"t_s": [0.0, 0.2], "roll_deg": [1.0]})
    assert recs.append_samples(rid, {"t_s": np.arange(10) * 0.2}) == 10
    assert recs.finish_live(rid)["n_samples"] == 10
    second = recs.create_live(78, 5.0)
    assert recs.get(second)["segment_index"] == 1


def test_live_gaps_are_stored_while_the_recording_is_open(store, settings):
    recs = store.recordings
    rid = recs.create_live(79, 50.0, start_tick=1000)
    recs.append_samples(rid, {"t_s": np.arange(10) / 50.0})
    gap = {"after_tick": 1009, "missing_records": 40, "reason": "unplugged", "at_t_s": 1.0}
    assert recs.update_live_damage(rid, {"source": "live", "gaps": [gap], "records_dropped": 40}) is True
    other = SqliteStore(settings)  # what another process (or the next start after a crash) reads
    try:
        row = other.recordings.get(rid)
        assert row["status"] == "recording" and row["start_tick"] == 1000
        assert row["damage"]["gaps"] == [gap]
        final = {"source": "live", "gaps": [gap], "records_dropped": 40, "records_salvaged": 10}
        recs.finish_live(rid, final)
        assert recs.update_live_damage(rid, {"gaps": []}) is False, "a closed recording keeps its final report"
        assert other.recordings.get(rid)["damage"] == final
    finally:
        other.close()
    with pytest.raises(NotFound):
        recs.update_live_damage(424242, {"gaps": []})


def test_each_thread_has_its_own_connection_and_transactions_nest(store):
    import threading

    mine = store._connections.get()
    theirs = []
    t = threading.Thread(target=lambda: theirs.append(store._connections.get()))
    t.start()
    t.join()
    assert theirs[0] is not mine and store._connections.get() is mine
    board = store.boards.get_or_create(80)
    with pytest.raises(RuntimeError, match="rolled back"):
        with store.transaction():
            store.boards.update(80, name="renamed")  # its own transaction joins the outer one
            store.boards.put_calibration(board["id"], '{"version": 1}')
            raise RuntimeError("rolled back")
    assert store.boards.get(80)["name"] == "board 80", "the inner writes went with the outer transaction"
    assert store.boards.calibrations(board["id"]) == []
    store.close()
    with pytest.raises(RuntimeError, match="closed"):
        store.boards.get(80)
