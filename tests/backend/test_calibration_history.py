"""A board's calibration history through HTTP on a real server (docs/calibration.md): versions
with their fit figures, compare, roll back (a new version, dumps reprocessed), due or never."""

from __future__ import annotations

import json
from datetime import UTC, datetime, timedelta

from backend_testkit import make_dump, upload

from backend.usecases.calibration_history import calibration_status
from fusion.calibration import Calibration


def _calibration(serial: int, scale: float, bias: float, rms_ut: float) -> dict:
    cal = json.loads(Calibration.identity(serial).to_json())
    cal["acc"]["J"] = [[scale, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    cal["acc"]["E"] = [bias, 0.0, 0.0]
    cal["notes"] = {"accel": {"residual_deg": [0.01, 0.02, 0.03, 0.01, 0.02, 0.04]}, "mag": {"residual_rms_ut": rms_ut}}
    return cal


def test_history_compare_and_roll_back(client):
    serial = 4242
    r = upload(client, make_dump(serial=serial), "board.bin")
    assert r.status_code in (200, 201), r.text
    h = client.get(f"/api/boards/{serial}/calibration-history").json()
    assert h["status"]["state"] == "never" and h["versions"] == []

    for scale, bias, rms in ((1.001, 0.05, 0.8), (1.004, 0.02, 0.5)):
        r = client.put(f"/api/boards/{serial}/calibration", json=_calibration(serial, scale, bias, rms))
        assert r.status_code in (200, 201), r.text
    h = client.get(f"/api/boards/{serial}/calibration-history").json()
    assert [v["version"] for v in h["versions"]] == [1, 2]
    assert [v["current"] for v in h["versions"]] == [False, True]
    assert h["status"]["state"] == "ok" and h["status"]["interval_days"] == 365
    assert h["versions"][0]["fit"]["acc_residual_max_deg"] == 0.04
    assert h["versions"][1]["fit"]["mag_residual_rms_ut"] == 0.5
    assert h["versions"][1]["parts"]["acc"]["J"][0][0] == 1.004

    c = client.get(f"/api/boards/{serial}/calibrations/compare", params={"a": 1, "b": 2}).json()
    assert abs(c["parts"]["acc"]["J_max_change"] - 0.003) < 1e-12
    assert abs(c["parts"]["acc"]["E_change"][0] - (-0.03)) < 1e-12
    assert c["parts"]["gyro"]["J_max_change"] == 0.0

    r = client.post(f"/api/boards/{serial}/calibrations/1/roll-back")
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["calibration"]["version"] == 3 and body["calibration"]["note"] == "roll back to version 1"
    assert body["reprocess_job_ids"], "the board's dump is queued again"
    h = client.get(f"/api/boards/{serial}/calibration-history").json()
    assert h["versions"][-1]["current"] and h["versions"][-1]["parts"]["acc"]["J"][0][0] == 1.001
    assert client.get(f"/api/boards/{serial}").json()["calibration_version"] == 3

    assert client.post(f"/api/boards/{serial}/calibrations/3/roll-back").status_code == 409  # already current
    assert client.post(f"/api/boards/{serial}/calibrations/9/roll-back").status_code == 404
    assert client.get(f"/api/boards/{serial}/calibrations/compare", params={"a": 1, "b": 9}).status_code == 404
    assert client.get("/api/boards/999/calibration-history").status_code == 404


def test_a_calibration_is_due_after_its_interval():
    made = datetime(2025, 1, 10, tzinfo=UTC)
    row = {"created_at": made.isoformat().replace("+00:00", "Z")}
    assert calibration_status(row, 365, now=made + timedelta(days=364))["state"] == "ok"
    due = calibration_status(row, 365, now=made + timedelta(days=365))
    assert due["state"] == "due" and due["due_at"] == "2026-01-10T00:00:00Z"
    assert calibration_status(None, 365)["state"] == "never"


def test_each_fleet_sets_its_own_interval_and_its_boards_are_flagged_by_it(client, settings):
    """Issue 12.2: a per-fleet interval (an admin's PATCH /api/fleets/{id}); the board list and
    the history flag a board due by its fleet's interval, or never calibrated."""
    import sqlite3

    calibrated, never = 4601, 4602
    for serial in (calibrated, never):
        assert upload(client, make_dump(serial=serial), f"b{serial}.bin").status_code in (200, 201)
    assert client.put(
        f"/api/boards/{calibrated}/calibration", json=_calibration(calibrated, 1.001, 0.0, 0.5)
    ).is_success
    made = datetime.now(UTC).replace(microsecond=0) - timedelta(days=60)
    made_iso = made.isoformat().replace("+00:00", "Z")
    with sqlite3.connect(settings.db_path) as db:  # installed 60 days ago
        db.execute(
            "UPDATE calibrations SET created_at = ? WHERE board_id = (SELECT id FROM boards WHERE serial = ?)",
            [made_iso, calibrated],
        )

    def status(serial: int) -> dict:
        (board,) = [b for b in client.get("/api/boards").json() if b["serial"] == serial]
        assert board["calibration_status"] == client.get(f"/api/boards/{serial}").json()["calibration_status"]
        history = client.get(f"/api/boards/{serial}/calibration-history").json()["status"]
        assert history == board["calibration_status"]
        return history

    (fleet,) = [f for f in client.get("/api/fleets").json() if f["id"] == 1]
    assert fleet["calibration_interval_days"] == 365 and fleet["calibration_interval_set"] is False
    assert status(calibrated)["state"] == "ok" and status(never)["state"] == "never"

    r = client.patch("/api/fleets/1", json={"calibration_interval_days": 30})
    assert r.status_code == 200, r.text
    assert r.json()["calibration_interval_days"] == 30 and r.json()["calibration_interval_set"] is True
    s = status(calibrated)
    assert s["state"] == "due" and s["interval_days"] == 30
    assert s["due_at"] == (made + timedelta(days=30)).isoformat().replace("+00:00", "Z")
    assert status(never)["state"] == "never"

    r = client.patch("/api/fleets/1", json={"calibration_interval_days": 90})
    assert r.status_code == 200 and status(calibrated)["state"] == "ok"
    r = client.patch("/api/fleets/1", json={"calibration_interval_days": None})
    assert r.status_code == 200 and r.json()["calibration_interval_set"] is False
    assert status(calibrated)["interval_days"] == 365
    for bad in (0, -5, 4000, "soon"):
        assert client.patch("/api/fleets/1", json={"calibration_interval_days": bad}).status_code == 422
    assert client.patch("/api/fleets/1", json={}).status_code == 422
