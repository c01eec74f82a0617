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
