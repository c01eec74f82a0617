"""The trip and its events, stored after fusion and served, against a real server and a real
SQLite file: the demo's storage-box dump (its ingest path: calibrated board, fragile profile,
format-2 dump with event bursts) fused by the worker's code, its events checked against the
simulator's truth; reviews kept across a reprocess; CSV and GeoJSON read back; the board's and
the dump's counts; refusals."""

from __future__ import annotations

import csv
import io
import json

import pytest
from backend_testkit import make_dump, process_queue, upload
from server_testkit import ServerThread

from backend.application import Application
from backend.event_exports import HEADER
from backend.permissions import Actor
from backend.settings import load_settings

DURATION_SCALE = 0.05  # the demo's shortest storage-box trip: 11 segments, the same events
TIME_TOLERANCE_S = 0.5  # issue 14 section 4: event time within 0.5 s at 5 Hz


@pytest.fixture(scope="module")
def trip_server(demo_storage_box_fused, tmp_path_factory):
    """A data dir holding the demo's storage-box dump, fused and its trip detected (this module's
    copy of the session's, conftest.py)."""
    data_dir = demo_storage_box_fused.copy_to(tmp_path_factory.mktemp("trips") / "data")
    settings = load_settings(data_dir, lease_s=30.0)
    with ServerThread(settings) as srv, srv.client(timeout_s=120) as client:
        yield client, settings, demo_storage_box_fused.dump_id, demo_storage_box_fused.sim


def _truth(sim, kind: str) -> list[dict]:
    return [e for e in sim.event_truth if e["kind"] == kind]


def test_the_storage_box_dump_has_bursts_and_its_trip_the_true_events(trip_server):
    client, _, dump_id, sim = trip_server
    assert sim.format_version == 2 and sum(len(s.bursts) for s in sim.segments) >= 2
    r = client.get(f"/api/dumps/{dump_id}/trip")
    assert r.status_code == 200, r.text
    trip = r.json()
    assert trip["profile"]["name"] == "fragile"  # the demo's storage box carries instruments
    recs = {x["id"]: x for x in client.get("/api/recordings", params={"dump": dump_id}).json()}
    assert len(trip["segments"]) == len(recs) == len(sim.segments)
    assert {s["recording_id"] for s in trip["segments"]} == set(recs)
    starts = [s["start_s"] for s in trip["segments"]]
    assert starts == sorted(starts) and len(trip["idle"]) == len(starts) - 1
    for seg in trip["segments"]:
        assert seg["start_utc_ms"] is not None and seg["start_utc"].endswith("Z")
    assert {leg["mode"] for leg in trip["legs"]} >= {"rest", "road"}
    assert trip["stops"] and all(s["duration_s"] >= 60 for s in trip["stops"])
    seen = [s for s in trip["stops"] if s["n_fixes"]]
    assert seen, trip["stops"]
    for stop in seen:  # a box standing still: its fixes agree to the receiver's few metres
        assert 0 <= stop["spread_m"] < 30 and stop["place"] is not None
        assert abs(stop["mean_lat_deg"] - stop["place"]["lat_deg"]) < 3e-4

    events = trip["events"]
    by_kind = {k: [e for e in events if e["kind"] == k] for k in ("shock", "drop", "tilt")}
    (drop_truth,) = _truth(sim, "drop")
    drops = [e for e in by_kind["drop"] if abs(e["t_s"] - drop_truth["t_s"]) <= TIME_TOLERANCE_S]
    assert len(drops) == 1, by_kind["drop"]
    drop = drops[0]
    assert drop["source"] == "burst" and drop["quality"] == "measured" and not drop["indicative"]
    assert drop["height_m"] == pytest.approx(drop_truth["height_m"], rel=0.10)  # from the burst's free fall
    assert drop["struck_face"] == "bottom (-Z)" and drop_truth["face"] == "-Z"
    assert drop["severity"] == "high" and drop["verdict"] == "fail"  # 1 m against fragile's 0.3 m
    assert drop["before"]["side_up"] == "top (+Z)" and drop["place"]["name"]

    (knock,) = _truth(sim, "knock")
    shocks = [e for e in by_kind["shock"] if abs(e["t_s"] - knock["t_s"]) <= TIME_TOLERANCE_S]
    assert len(shocks) == 1, by_kind["shock"]
    shock = shocks[0]  # 4.6 g on the standard board's +-1.7 g part: a lower bound, never a peak
    assert shock["quality"] == "saturated" and shock["saturated"] and shock["label"].startswith(">= 1.7 g")
    assert shock["verdict"] == "undetermined"

    (tilt_truth,) = _truth(sim, "tilt")
    tilts = [e for e in by_kind["tilt"] if abs(e["t_s"] - tilt_truth["t_s"]) <= 2.0]
    assert len(tilts) == 1, by_kind["tilt"]
    assert tilts[0]["max_tilt_deg"] == pytest.approx(tilt_truth["tilt_deg"], abs=2.0)

    for e in events:  # each event on its recording's own time axis, inside that recording
        rec = recs[e["recording_id"]]
        assert -1.0 <= e["t_recording_s"] <= rec["duration_s"] + 1.0, (e, rec["duration_s"])
        assert e["utc_ms"] is not None and e["utc"].endswith("Z")
        assert e["review"] == {"reviewed": False, "note": "", "reviewed_by": None, "reviewed_at": None}
    track = trip["track"]
    assert 100 <= track["n"] <= 2000 and len(track["lat_deg"]) == len(track["leg"]) == track["n"]
    assert set(track["segment_index"]) <= {s["segment_index"] for s in trip["segments"]}
    assert all(0 <= leg < len(trip["legs"]) for leg in track["leg"])
    assert trip["verdict"] == "fail" and trip["counts"]["high"] >= 2


def test_another_profile_judges_the_same_events_without_detecting_again(trip_server):
    client, _, dump_id, _ = trip_server
    fragile = client.get(f"/api/dumps/{dump_id}/trip").json()
    robust = client.get(f"/api/dumps/{dump_id}/trip", params={"profile": "robust"}).json()
    assert robust["profile"]["name"] == "robust" and robust["detected_at"] == fragile["detected_at"]
    assert [e["id"] for e in robust["events"]] == [e["id"] for e in fragile["events"]]
    drop = next(e for e in robust["events"] if e["kind"] == "drop" and e["source"] == "burst")
    assert drop["verdict"] == ("fail" if drop["height_m"] >= 1.0 else "pass")  # robust's limit: 1.0 m, measured
    assert client.get(f"/api/dumps/{dump_id}/trip", params={"profile": "nope"}).status_code == 422
    names = [p["name"] for p in client.get("/api/profiles").json()]
    assert names[0] == "standard" and set(names) == {"fragile", "standard", "robust"}


def test_events_per_dump_and_per_recording_filtered(trip_server):
    client, _, dump_id, _ = trip_server
    every = client.get(f"/api/dumps/{dump_id}/events").json()
    assert [e["t_s"] for e in every] == sorted(e["t_s"] for e in every)
    drops = client.get(f"/api/dumps/{dump_id}/events", params={"kind": "drop"}).json()
    assert drops and {e["kind"] for e in drops} == {"drop"}
    two = client.get(f"/api/dumps/{dump_id}/events", params=[("kind", "drop"), ("kind", "tilt")]).json()
    assert {e["kind"] for e in two} <= {"drop", "tilt"} and len(two) == sum(e["kind"] != "shock" for e in every)
    high = client.get(f"/api/dumps/{dump_id}/events", params={"severity": "high"}).json()
    assert high and all(e["severity"] == "high" for e in high)
    rec_id = drops[0]["recording_id"]
    whole = client.get(f"/api/recordings/{rec_id}/trip").json()  # a dump's recording: the dump's trip
    assert whole["dump_id"] == dump_id and whole["live_recording_id"] is None
    assert [e["id"] for e in whole["events"]] == [e["id"] for e in every]
    in_rec = client.get(f"/api/recordings/{rec_id}/events").json()
    assert drops[0]["id"] in {e["id"] for e in in_rec} and all(e["recording_id"] == rec_id for e in in_rec)
    assert client.get(f"/api/dumps/{dump_id}/events", params={"kind": "explosion"}).status_code == 422


def test_counts_by_severity_on_the_board_and_the_dump(trip_server):
    client, _, dump_id, sim = trip_server
    trip = client.get(f"/api/dumps/{dump_id}/trip").json()
    dump = client.get(f"/api/dumps/{dump_id}").json()
    assert dump["event_counts"] == trip["counts"] and dump["trip_verdict"] == "fail"
    assert dump["trip_profile"] == "fragile"
    board = client.get(f"/api/boards/{sim.board_serial}").json()
    assert board["event_counts"] == trip["counts"] and board["trips_failed"] == 1
    assert board["transport_profile"] == "fragile" and board["transport_profile_set"]
    listed = {d["id"]: d for d in client.get("/api/dumps").json()}
    assert listed[dump_id]["event_counts"] == trip["counts"]


def test_a_new_board_profile_regrades_the_stored_events(trip_server):
    client, _, dump_id, sim = trip_server
    serial = sim.board_serial
    try:
        r = client.patch(f"/api/boards/{serial}", json={"transport_profile": "robust"})
        assert r.status_code == 200, r.text
        robust = client.get(f"/api/dumps/{dump_id}/trip", params={"profile": "robust"}).json()["counts"]
        assert r.json()["event_counts"] == robust
        assert client.get(f"/api/dumps/{dump_id}").json()["event_counts"] == robust
        assert client.patch(f"/api/boards/{serial}", json={"transport_profile": "gentle"}).status_code == 422
        cleared = client.patch(f"/api/boards/{serial}", json={"clear_transport_profile": True}).json()
        assert cleared["transport_profile"] == "standard" and not cleared["transport_profile_set"]
    finally:
        client.patch(f"/api/boards/{serial}", json={"transport_profile": "fragile"})


def _session_of(settings, name: str, role: str) -> dict[str, str]:
    """The cookies of a new user with `role` in fleet 1 (through the use cases, as the CLI)."""
    from backend.api.common import SESSION_COOKIE
    from backend.usecases import accounts

    application = Application(settings)
    try:
        cli = Actor.cli()
        if application.store.accounts.find_user(name) is None:
            accounts.add_user(application, cli, name, None)
        accounts.set_member(application, cli, 1, name, role)
        return {SESSION_COOKIE: accounts.open_session(application, cli, name)}
    finally:
        application.close()


def test_a_dump_profile_overrides_the_boards_and_regrades_its_trip_without_detecting(trip_server):
    import httpx
    import pypdf

    client, settings, dump_id, sim = trip_server
    serial = sim.board_serial
    before = client.get(f"/api/dumps/{dump_id}/trip").json()
    assert (before["profile"]["name"], before["profile_source"]) == ("fragile", "board")
    assert before["dump_profile"] is None and before["board_profile"] == "fragile"
    try:
        r = client.patch(f"/api/dumps/{dump_id}", json={"transport_profile": "robust"})
        assert r.status_code == 200, r.text
        assert r.json()["transport_profile"] == "robust" and r.json()["trip_profile"] == "robust"
        after = client.get(f"/api/dumps/{dump_id}/trip").json()
        assert (after["profile"]["name"], after["profile_source"], after["dump_profile"]) == (
            "robust",
            "dump",
            "robust",
        )
        # graded again, not detected again: the same events (ids, times), robust's grades stored
        asked = client.get(f"/api/dumps/{dump_id}/trip", params={"profile": "robust"}).json()
        assert after["detected_at"] == before["detected_at"]
        assert [e["id"] for e in after["events"]] == [e["id"] for e in before["events"]]
        assert [(e["severity"], e["verdict"]) for e in after["events"]] == [
            (e["severity"], e["verdict"]) for e in asked["events"]
        ]
        assert [e["severity"] for e in after["events"]] != [e["severity"] for e in before["events"]]
        assert after["counts"] == asked["counts"] == r.json()["event_counts"]
        stored = client.get(f"/api/dumps/{dump_id}/events").json()  # the stored rows carry the new grades
        assert [e["severity"] for e in stored] == [e["severity"] for e in asked["events"]]
        # the trip report judges by it
        pdf = client.get(f"/api/dumps/{dump_id}/report.pdf")
        assert pdf.status_code == 200
        text = " ".join(p.extract_text() for p in pypdf.PdfReader(io.BytesIO(pdf.content)).pages)
        assert "Profile: robust" in " ".join(text.split())
        # the board's own profile changing leaves the dump's in force
        assert client.patch(f"/api/boards/{serial}", json={"transport_profile": "standard"}).status_code == 200
        kept = client.get(f"/api/dumps/{dump_id}/trip").json()
        assert (kept["profile"]["name"], kept["board_profile"]) == ("robust", "standard")
        # cleared: the board's applies again
        r = client.patch(f"/api/dumps/{dump_id}", json={"clear_transport_profile": True})
        assert r.status_code == 200 and r.json()["transport_profile"] is None
        back = client.get(f"/api/dumps/{dump_id}/trip").json()
        assert (back["profile"]["name"], back["profile_source"]) == ("standard", "board")
        # refusals: an unknown name, an unknown field, no such dump, an operator (admins only)
        assert client.patch(f"/api/dumps/{dump_id}", json={"transport_profile": "gentle"}).status_code == 422
        assert client.patch(f"/api/dumps/{dump_id}", json={"profile": "robust"}).status_code == 422
        assert client.patch("/api/dumps/999999", json={"transport_profile": "robust"}).status_code == 404
        operator = _session_of(settings, "opal", "operator")
        with httpx.Client(base_url=str(client.base_url), cookies=operator, headers=client.headers) as op:
            refused = op.patch(f"/api/dumps/{dump_id}", json={"transport_profile": "robust"})
            assert refused.status_code == 403, refused.text
        assert client.get(f"/api/dumps/{dump_id}").json()["transport_profile"] is None
        # audit-logged: who, which dump, from what to what
        audit = [a for a in client.get("/api/audit").json() if a["action"] == "dump.edit"]
        assert len(audit) == 2 and {a["target"] for a in audit} == {f"dump {dump_id}"}
        newest, older = audit
        assert older["detail"]["transport_profile"] == "robust" and older["detail"]["transport_profile_before"] is None
        assert newest["detail"]["transport_profile"] is None and newest["actor"].startswith("user:")
    finally:
        client.patch(f"/api/dumps/{dump_id}", json={"clear_transport_profile": True})
        client.patch(f"/api/boards/{serial}", json={"transport_profile": "fragile"})
    assert client.get(f"/api/dumps/{dump_id}/trip").json()["profile"]["name"] == "fragile"


def test_a_review_is_stored_with_who_and_when_and_kept_across_a_reprocess(trip_server):
    client, settings, dump_id, _ = trip_server
    before = client.get(f"/api/dumps/{dump_id}/events").json()
    drop = next(e for e in before if e["kind"] == "drop")
    r = client.put(f"/api/events/{drop['id']}/review", json={"reviewed": True, "note": "box opened: contents fine"})
    assert r.status_code == 200, r.text
    review = r.json()["review"]
    assert review["reviewed"] and review["note"] == "box opened: contents fine"
    assert review["reviewed_by"] == "user:admin" and review["reviewed_at"].endswith("Z")
    unreviewed = client.get(f"/api/dumps/{dump_id}/events", params={"reviewed": "false"}).json()
    assert drop["id"] not in {e["id"] for e in unreviewed}
    assert client.get(f"/api/dumps/{dump_id}").json()["events_unreviewed"] == len(unreviewed)

    assert client.post(f"/api/dumps/{dump_id}/reprocess").status_code == 202
    assert process_queue(settings) == 1
    after = client.get(f"/api/dumps/{dump_id}/events").json()
    assert {(e["id"], e["kind"]) for e in after} == {(e["id"], e["kind"]) for e in before}
    kept = next(e for e in after if e["id"] == drop["id"])
    assert kept["review"] == review and kept["t_s"] == pytest.approx(drop["t_s"], abs=TIME_TOLERANCE_S)
    assert client.get(f"/api/events/{drop['id']}").json()["review"] == review


def test_csv_and_geojson_read_back(trip_server):
    client, _, dump_id, _ = trip_server
    events = client.get(f"/api/dumps/{dump_id}/events").json()
    tilt = next(e for e in events if e["kind"] == "tilt")
    note = 'leaned on a pallet, "no damage",\nchecked twice'
    client.put(f"/api/events/{tilt['id']}/review", json={"reviewed": True, "note": note})

    r = client.get(f"/api/dumps/{dump_id}/events.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert f'filename="dump-{dump_id}-events.csv"' in r.headers["content-disposition"]
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert list(rows[0]) == HEADER and len(rows) == len(events)
    by_id = {int(row["event_id"]): row for row in rows}
    for e in events:
        row = by_id[e["id"]]
        assert row["utc_ms"] == str(e["utc_ms"])  # exact integer milliseconds
        assert float(row["t_trip_s"]) == e["t_s"] and row["kind"] == e["kind"]
    assert by_id[tilt["id"]]["review_note"] == note and by_id[tilt["id"]]["reviewed"] == "true"
    drop = next(e for e in events if e["kind"] == "drop")
    assert float(by_id[drop["id"]]["height_m"]) == drop["height_m"]

    g = client.get(f"/api/dumps/{dump_id}/events.geojson")
    assert g.headers["content-type"].startswith("application/geo+json")
    assert f'filename="dump-{dump_id}-events.geojson"' in g.headers["content-disposition"]
    doc = json.loads(g.text)
    assert doc["type"] == "FeatureCollection" and len(doc["features"]) == len(events)
    feat = next(f for f in doc["features"] if f["id"] == tilt["id"])
    assert feat["geometry"]["type"] == "Point"
    assert feat["geometry"]["coordinates"] == [tilt["place"]["lon_deg"], tilt["place"]["lat_deg"]]
    assert feat["properties"]["review_note"] == note and feat["properties"]["utc_ms"] == tilt["utc_ms"]


def test_refusals(trip_server):
    client, _, dump_id, _ = trip_server
    event_id = client.get(f"/api/dumps/{dump_id}/events").json()[0]["id"]
    too_long = client.put(f"/api/events/{event_id}/review", json={"reviewed": True, "note": "x" * 4001})
    assert too_long.status_code == 422 and too_long.json()["error"]["code"] == "invalid_request"
    assert client.put(f"/api/events/{event_id}/review", json={"reviewed": "maybe"}).status_code == 422
    assert client.put(f"/api/events/{event_id}/review", json={"note": "no mark"}).status_code == 422
    assert client.get(f"/api/events/{event_id}").json()["review"]["note"] != "x" * 4001  # nothing stored
    for path in (
        f"/api/dumps/{dump_id + 999}/trip",
        f"/api/dumps/{dump_id + 999}/events",
        f"/api/dumps/{dump_id + 999}/events.csv",
        f"/api/dumps/{dump_id + 999}/events.geojson",
        "/api/recordings/999999/events",
        "/api/recordings/999999/trip",
        "/api/events/999999",
    ):
        r = client.get(path)
        assert r.status_code == 404 and r.json()["error"]["code"] == "not_found", (path, r.text)
    missing = client.put("/api/events/999999/review", json={"reviewed": True, "note": ""})
    assert missing.status_code == 404


def test_a_dump_not_yet_fused_has_no_trip_yet(trip_server):
    client, settings, _, _ = trip_server
    r = upload(client, make_dump(serial=3101, segments=(300,)), "short.bin")
    dump_id = r.json()["dump"]["id"]
    pending = client.get(f"/api/dumps/{dump_id}/trip")
    assert pending.status_code == 409 and pending.json()["error"]["code"] == "trip_not_ready"
    assert client.get(f"/api/dumps/{dump_id}").json()["trip_verdict"] is None
    process_queue(settings)
    trip = client.get(f"/api/dumps/{dump_id}/trip")
    assert trip.status_code == 200, trip.text
    assert len(trip.json()["segments"]) == 1


def test_the_trip_endpoints_are_in_the_schema(trip_server):
    client, *_ = trip_server
    schema = client.get("/openapi.json").json()
    paths = schema["paths"]
    for path in (
        "/api/dumps/{dump_id}/trip",
        "/api/dumps/{dump_id}/events",
        "/api/dumps/{dump_id}/events.csv",
        "/api/dumps/{dump_id}/events.geojson",
        "/api/recordings/{recording_id}/events",
        "/api/recordings/{recording_id}/trip",
        "/api/events/{event_id}/review",
        "/api/profiles",
    ):
        assert path in paths, path
    assert "409" in paths["/api/dumps/{dump_id}/trip"]["get"]["responses"]
    note = schema["components"]["schemas"]["ReviewIn"]["properties"]["note"]
    assert note["maxLength"] == 4000


def test_a_finished_live_recording_gets_its_events(trip_server):
    """A live session is its own one-segment trip: replayed here from the stored samples of the
    dump's segment that holds the tilt, through the live recorder's use cases. (The fused series
    keeps no record flags, so a drop whose impact only the ACC_SATURATED flag shows is not
    found from a live session's records; the tilt, from the attitude, is.)"""
    from backend.usecases import live_recordings, recordings
    from fusion.columns import FUSED_COLUMNS

    client, settings, dump_id, sim = trip_server
    tilt = next(e for e in client.get(f"/api/dumps/{dump_id}/events").json() if e["kind"] == "tilt")
    application = Application(settings)
    actor = Actor.system("live")
    try:
        data, *_ = recordings.read_series(application, actor, tilt["recording_id"])
        rec = client.get(f"/api/recordings/{tilt['recording_id']}").json()
        live_id = live_recordings.begin_live_recording(
            application, actor, board_serial=sim.board_serial, rate_hz=rec["rate_hz"], start_tick=0, start_utc_ms=None
        )
        half = len(data["t_s"]) // 2
        for part in (slice(0, half), slice(half, None)):  # two flushes, as the recorder writes them
            live_recordings.append_live_samples(
                application, actor, live_id, {k: v[part] for k, v in data.items() if k in FUSED_COLUMNS}
            )
        live_recordings.finish_live_recording(application, actor, live_id, {"gaps": []})
    finally:
        application.close()
    events = client.get(f"/api/recordings/{live_id}/events").json()
    tilts = [e for e in events if e["kind"] == "tilt"]
    assert len(tilts) == 1, events
    live_tilt = tilts[0]
    assert live_tilt["dump_id"] is None and live_tilt["recording_id"] == live_id
    assert live_tilt["t_recording_s"] == pytest.approx(tilt["t_recording_s"], abs=TIME_TOLERANCE_S)
    assert live_tilt["max_tilt_deg"] == pytest.approx(tilt["max_tilt_deg"], abs=0.5)
    trip = client.get(f"/api/recordings/{live_id}/trip").json()  # its own one-segment trip
    assert trip["dump_id"] is None and trip["live_recording_id"] == live_id
    assert [s["recording_id"] for s in trip["segments"]] == [live_id] and trip["idle"] == []
    assert [e["id"] for e in trip["events"]] == [e["id"] for e in events]
    assert trip["profile"]["name"] == "fragile" and trip["verdict"] == "fail"  # 38 deg against 30
    board = client.get(f"/api/boards/{sim.board_serial}").json()
    assert board["event_counts"]["high"] + board["event_counts"]["medium"] + board["event_counts"]["low"] > sum(
        client.get(f"/api/dumps/{dump_id}").json()["event_counts"][k] for k in ("high", "medium", "low")
    )


def test_mrec_events_reads_the_stored_trip(trip_server):
    from typer.testing import CliRunner

    from backend.cli import app as cli_app

    client, settings, dump_id, _ = trip_server
    events = client.get(f"/api/dumps/{dump_id}/events").json()
    runner = CliRunner()
    r = runner.invoke(cli_app, ["events", "--dump-id", str(dump_id), "--data-dir", str(settings.data_dir)])
    assert r.exit_code == 0, r.output
    assert "profile fragile: FAIL" in r.output
    for e in events:
        assert f"#{e['id']}" in r.output
    r = runner.invoke(
        cli_app,
        ["events", "--dump-id", str(dump_id), "--data-dir", str(settings.data_dir), "--json", "--profile", "robust"],
    )
    doc = json.loads(r.output)
    assert doc["evaluation"]["profile"]["name"] == "robust"
    assert [e["id"] for e in doc["events"]] == [e["id"] for e in events]
    missing = runner.invoke(cli_app, ["events", "--dump-id", "999", "--data-dir", str(settings.data_dir)])
    assert missing.exit_code == 4 and "no dump 999" in missing.output
    both = runner.invoke(cli_app, ["events", "dump.bin", "--dump-id", "1", "--data-dir", str(settings.data_dir)])
    assert both.exit_code == 2


def test_a_detection_that_fails_keeps_the_fused_results_and_says_why(client, settings, monkeypatch):
    import transport

    def broken(*args, **kwargs):
        raise RuntimeError("detector out of order")

    monkeypatch.setattr(transport, "detect", broken)
    dump_id = upload(client, make_dump(serial=3102, segments=(300,)), "d.bin").json()["dump"]["id"]
    assert process_queue(settings) == 1
    dump = client.get(f"/api/dumps/{dump_id}").json()
    assert dump["status"] == "ready" and len(dump["recording_ids"]) == 1  # the fusion's results are kept
    assert "detector out of order" in dump["trip_error"] and dump["trip_verdict"] is None
    r = client.get(f"/api/dumps/{dump_id}/trip")
    assert r.status_code == 422 and r.json()["error"]["code"] == "no_trip_report"
    assert "detector out of order" in r.json()["error"]["message"]
    job = client.get(f"/api/dumps/{dump_id}/jobs").json()[0]
    assert job["state"] == "done" and "detector out of order" in job["result"]["events_error"]
