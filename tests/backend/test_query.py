"""The query API over fused results: recordings, series with downsampling, track and exports."""

from __future__ import annotations

import csv
import io
import json

import gpxpy
import numpy as np
import pytest
from backend_testkit import make_dump, process_queue, upload


@pytest.fixture
def fused(client, settings):
    """Two boards' dumps uploaded and fused: {serial: [recording, ...]}."""
    upload(client, make_dump(serial=4001, segments=(6000, 500)))
    upload(client, make_dump(serial=4002, segments=(300,), seed=7))
    assert process_queue(settings) == 2
    out: dict[int, list] = {}
    for rec in client.get("/api/recordings").json():
        out.setdefault(rec["board_serial"], []).append(rec)
    for recs in out.values():
        recs.sort(key=lambda r: r["segment_index"])
    return out


def test_recordings_filter_by_board_and_time(client, fused):
    assert len(client.get("/api/recordings").json()) == 3
    assert [r["n_samples"] for r in client.get("/api/recordings", params={"board": 4001}).json()] in (
        [500, 6000],
        [6000, 500],
    )
    assert client.get("/api/recordings", params={"board": 9999}).json() == []
    long = fused[4001][0]
    assert long["start_utc"].endswith("Z") and long["end_utc_ms"] > long["start_utc_ms"]
    assert long["duration_s"] == pytest.approx((6000 - 1) / 5.0)
    after_first = long["end_utc_ms"] + 1
    ids = {r["id"] for r in client.get("/api/recordings", params={"board": 4001, "start": after_first}).json()}
    assert ids == {fused[4001][1]["id"]}
    iso_end = long["start_utc"]
    ids = {r["id"] for r in client.get("/api/recordings", params={"end": iso_end}).json()}
    assert long["id"] in ids and fused[4001][1]["id"] not in ids
    assert client.get("/api/recordings", params={"start": "yesterday"}).status_code == 400
    one = client.get(f"/api/recordings/{long['id']}").json()
    assert one["summary"]["max_speed_mps"] == pytest.approx(10.0, abs=0.5)
    assert client.get("/api/recordings/99999").status_code == 404


def test_recordings_carry_their_start_tick(client, fused):
    """The board tick of each recording's first record: make_dump starts at 1000, 50 ticks between segments."""
    assert [r["start_tick"] for r in fused[4001]] == [1000, 1000 + 6000 + 50]
    assert fused[4002][0]["start_tick"] == 1000
    one = client.get(f"/api/recordings/{fused[4001][1]['id']}").json()
    assert one["start_tick"] == 7050
    spec = client.get("/openapi.json").json()
    assert "start_tick" in spec["components"]["schemas"]["Recording"]["properties"]


def test_numbers_beyond_sqlite_integers_are_refused_not_a_500(client):
    huge = 2**70
    for path in (
        f"/api/recordings/{huge}",
        f"/api/recordings/{huge}/series",
        f"/api/recordings/{huge}/export.csv",
        f"/api/boards/{huge}",
        f"/api/boards/{huge}/calibrations",
        f"/api/dumps/{huge}",
        f"/api/dumps/{huge}/raw",
        f"/api/jobs/{huge}",
        f"/api/recordings?board={huge}",
        f"/api/recordings?dump={huge}",
        f"/api/dumps?board={huge}",
    ):
        r = client.get(path)
        assert r.status_code == 422 and r.json()["error"]["code"] == "invalid_request", (path, r.text)
    assert client.post(f"/api/dumps/{huge}/reprocess").status_code == 422
    assert client.patch(f"/api/boards/{huge}", json={"name": "x"}).status_code == 422
    r = client.get("/api/recordings", params={"start": str(huge)})
    assert r.status_code == 400 and r.json()["error"]["code"] == "bad_time"
    assert client.get(f"/api/recordings/{2**63 - 1}").status_code == 404


def test_boards_list_counts(client, fused):
    boards = {b["serial"]: b for b in client.get("/api/boards").json()}
    assert boards[4001]["n_recordings"] == 2 and boards[4001]["n_dumps"] == 1
    assert boards[4001]["calibration_version"] is None
    assert boards[4002]["n_recordings"] == 1
    assert client.get("/api/boards/4001").json()["serial"] == 4001
    assert client.patch("/api/boards/4001", json={"name": "box 17", "notes": "blue crate"}).json()["name"] == "box 17"
    assert client.get("/api/boards/5555").status_code == 404
    assert client.get("/api/boards/4001/calibration").status_code == 404


def test_a_bad_calibration_is_refused_and_nothing_changes(client, fused):
    from fusion.calibration import Calibration

    good = json.loads(Calibration.identity(4001).to_json())
    r = client.put("/api/boards/5555/calibration", json=good)
    assert r.status_code == 404 and r.json()["error"]["code"] == "not_found"  # an unknown board, first
    r = client.put("/api/boards/4001/calibration", json={"accel": "not a matrix"})
    assert r.status_code == 422 and r.json()["error"]["code"] == "bad_calibration", r.text
    r = client.put("/api/boards/4002/calibration", json=good)
    assert r.status_code == 422 and r.json()["error"]["code"] == "wrong_board", r.text
    assert client.get("/api/boards/4001/calibrations").json() == []
    assert client.get("/api/boards/4002/calibrations").json() == []
    jobs_before = client.get("/api/jobs").json()
    r = client.put("/api/boards/4001/calibration", json=good, params={"reprocess": "false"})
    assert r.status_code == 200 and r.json()["reprocess_job_ids"] == [] and r.json()["calibration"]["version"] == 1
    assert client.get("/api/jobs").json() == jobs_before


def test_series_full_resolution(client, fused):
    rec = fused[4001][0]
    s = client.get(f"/api/recordings/{rec['id']}/series", params={"fields": "roll_deg,speed_mps"}).json()
    assert s["fields"] == ["roll_deg", "speed_mps"]
    assert s["units"] == {"t_s": "s", "roll_deg": "deg", "speed_mps": "m/s"}
    assert s["downsampled"] is False
    assert s["n"] == s["n_total"] == 6000
    assert len(s["t_s"]) == len(s["series"]["roll_deg"]) == 6000
    assert np.allclose(np.diff(s["t_s"]), 0.2)
    assert np.nanmax(np.array(s["series"]["speed_mps"], float)) == pytest.approx(10.0, abs=0.5)


def test_series_downsampled_keeps_extremes(client, fused):
    rec = fused[4001][0]
    full = client.get(f"/api/recordings/{rec['id']}/series", params={"fields": "roll_deg,pitch_deg"}).json()
    s = client.get(f"/api/recordings/{rec['id']}/series", params={"fields": "roll_deg,pitch_deg", "points": 500}).json()
    assert s["downsampled"] is True and s["n_total"] == 6000
    assert 250 <= s["n"] <= 500
    assert s["t_s"] == sorted(s["t_s"])
    for f in ("roll_deg", "pitch_deg"):
        whole = np.array(full["series"][f], float)
        part = np.array(s["series"][f], float)
        assert np.nanmax(part) == np.nanmax(whole) and np.nanmin(part) == np.nanmin(whole)
    few = client.get(f"/api/recordings/{rec['id']}/series", params={"fields": "roll_deg", "points": 100000}).json()
    assert few["downsampled"] is False and few["n"] == 6000


def test_series_time_window_and_errors(client, fused):
    rec = fused[4001][0]
    s = client.get(f"/api/recordings/{rec['id']}/series", params={"fields": "alt_m", "t_min": 100, "t_max": 200}).json()
    assert s["n"] == 501 and s["t_s"][0] == pytest.approx(100) and s["t_s"][-1] == pytest.approx(200)
    bad = client.get(f"/api/recordings/{rec['id']}/series", params={"fields": "roll_deg,warp_factor"})
    assert bad.status_code == 400 and bad.json()["error"]["code"] == "unknown_field"
    assert client.get(f"/api/recordings/{rec['id']}/series", params={"points": 1}).status_code == 422
    assert client.get("/api/recordings/424242/series").status_code == 404
    every = client.get(f"/api/recordings/{rec['id']}/series", params={"points": 200}).json()
    assert "heading_deg" in every["series"] and "t_s" not in every["series"]


def test_track_geojson(client, fused):
    rec = fused[4001][0]
    r = client.get(f"/api/recordings/{rec['id']}/track.geojson")
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/geo+json")
    doc = r.json()
    line, start, end = doc["features"]
    coords = np.array(line["geometry"]["coordinates"])
    assert line["geometry"]["type"] == "LineString"
    assert coords.shape[1] == 3 and coords.shape[0] > 5000
    assert np.all(np.abs(coords[:, 0] - 114.36) < 1e-3)  # lon constant
    assert coords[-1, 1] > coords[0, 1] + 0.05  # went north about 12 km
    assert (
        start["properties"]["kind"] == "start"
        and start["geometry"]["coordinates"] == line["geometry"]["coordinates"][0]
    )
    small = client.get(f"/api/recordings/{rec['id']}/track.geojson", params={"points": 200}).json()
    assert len(small["features"][0]["geometry"]["coordinates"]) <= 200


def test_export_csv(client, fused):
    rec = fused[4002][0]
    r = client.get(f"/api/recordings/{rec['id']}/export.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(r.text)))
    header, body = rows[0], rows[1:]
    assert header[:3] == ["t_s", "utc", "utc_ms"] and "roll_deg" in header and "temp_c" in header
    assert len(body) == rec["n_samples"] == 300
    assert body[0][1].endswith("Z")
    some = client.get(f"/api/recordings/{rec['id']}/export.csv", params={"fields": "roll_deg"}).text.splitlines()
    assert some[0] == "t_s,utc,roll_deg,calibration_id" and len(some) == 301


def test_export_gpx(client, fused):
    rec = fused[4002][0]
    r = client.get(f"/api/recordings/{rec['id']}/export.gpx")
    assert r.status_code == 200
    gpx = gpxpy.parse(r.text)
    pts = gpx.tracks[0].segments[0].points
    assert len(pts) >= 55  # 1 Hz fixes over 60 s (bridged positions left out)
    assert pts[0].time is not None and pts[-1].time > pts[0].time
    assert pts[-1].latitude > pts[0].latitude
    assert pts[0].elevation is not None


def test_openapi_documents_the_api(client):
    spec = client.get("/openapi.json").json()
    for path in ("/api/dumps", "/api/recordings/{recording_id}/series", "/api/jobs/{job_id}", "/api/boards"):
        assert path in spec["paths"]
    assert client.get("/docs").status_code == 200


def test_jobs_list_and_unknown(client, fused):
    jobs = client.get("/api/jobs").json()
    assert len(jobs) == 2 and all(j["state"] == "done" for j in jobs)
    assert client.get("/api/jobs", params={"state": "failed"}).json() == []
    assert client.get("/api/jobs/777").status_code == 404
    ev = client.get("/api/jobs/events", params={"ids": ",".join(str(j["id"]) for j in jobs)})
    events = [json.loads(line[6:]) for line in ev.text.splitlines() if line.startswith("data: ")]
    assert {e.get("id") for e in events[:-1]} == {j["id"] for j in jobs}
    assert events[-1] == {"ids": sorted(j["id"] for j in jobs)}


def test_a_dumps_recordings_in_recorded_order_with_trigger_and_start(client, fused):
    """Issue 15 item 12: the upload row lists a dump's recordings in the order the board made
    them, each saying which trigger started it and when."""
    dump_id = fused[4001][0]["dump_id"]
    oldest = client.get("/api/recordings", params={"dump": dump_id, "order": "oldest"}).json()
    newest = client.get("/api/recordings", params={"dump": dump_id}).json()
    assert [r["segment_index"] for r in oldest] == [0, 1] and newest == oldest[::-1]
    assert all(r["trigger"] == "MOTION" and r["start_utc"].endswith("Z") and r["source"] == "dump" for r in oldest)
    assert oldest[0]["start_utc_ms"] < oldest[1]["start_utc_ms"]
    assert client.get("/api/recordings", params={"order": "sideways"}).status_code == 422


@pytest.mark.parametrize("points", [500, 2000, 3000])
def test_series_returns_about_the_points_asked(client, fused, points):
    """Issue 15 item 22: points=3000 returned about 2,000 (the fields' picks overlap)."""
    rec = fused[4001][0]
    fields = "roll_deg,pitch_deg,heading_deg,alt_m,speed_mps,east_m,north_m"
    s = client.get(f"/api/recordings/{rec['id']}/series", params={"fields": fields, "points": points}).json()
    assert s["downsampled"] is True and s["n_total"] == 6000
    assert abs(s["n"] - points) <= 0.03 * points, s["n"]
    assert s["t_s"] == sorted(s["t_s"]) and len(set(s["t_s"])) == s["n"]
