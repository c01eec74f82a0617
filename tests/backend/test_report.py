"""The trip report (docs/report.md) of the demo's storage-box trip (its ingest path: calibrated
board, fragile profile, format-2 dump with a drop, a knock and a tilt in bursts), fused by the
worker's code into a real SQLite file and served on 127.0.0.1; the PDF read back (pypdf's text
extraction) and checked against the API and the stored dump, and kept in test-output/."""

from __future__ import annotations

import hashlib
import io
import json
import re
from pathlib import Path

import pypdf
import pytest
from backend_testkit import process_queue
from typer.testing import CliRunner

from backend.cli import app as cli
from backend.report import content as report_content

OUTPUT = Path(__file__).resolve().parents[2] / "test-output"
A4_PT, LETTER_PT = (595, 842), (612, 792)


def pdf_text(pdf: bytes) -> tuple[str, list[tuple[int, int]]]:
    reader = pypdf.PdfReader(io.BytesIO(pdf))
    sizes = [(round(float(p.mediabox.width)), round(float(p.mediabox.height))) for p in reader.pages]
    return "\n".join(p.extract_text() for p in reader.pages), sizes


def flat(text: str) -> str:
    """Text extraction breaks lines inside table cells: compare with white space squeezed."""
    return re.sub(r"\s+", " ", text)


@pytest.fixture(scope="module")
def trip_dump(demo_storage_box_fused, tmp_path_factory):
    """The demo's storage-box trip (backend/commands/demo.py's ingest path), fused: this module's
    copy of the session's (conftest.py)."""
    from server_testkit import ServerThread

    from backend.settings import load_settings

    data_dir = demo_storage_box_fused.copy_to(tmp_path_factory.mktemp("report-data"))
    settings = load_settings(data_dir)
    with ServerThread(settings) as srv, srv.client(timeout_s=120) as client:
        yield {
            "client": client,
            "dump_id": demo_storage_box_fused.dump_id,
            "image": demo_storage_box_fused.sim.image(),
            "settings": settings,
            "data_dir": data_dir,
        }


def test_report_matches_the_api_and_the_stored_dump(trip_dump):
    client, dump_id = trip_dump["client"], trip_dump["dump_id"]
    trip = client.get(f"/api/dumps/{dump_id}/trip").json()
    dump = client.get(f"/api/dumps/{dump_id}").json()
    events = client.get(f"/api/dumps/{dump_id}/events").json()
    raw = client.get(f"/api/dumps/{dump_id}/raw").content

    r = client.get(f"/api/dumps/{dump_id}/report.pdf")
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/pdf"
    assert f"dump-{dump_id}-report.pdf" in r.headers["content-disposition"]
    OUTPUT.mkdir(exist_ok=True)
    (OUTPUT / "trip-report-demo-storage-box.pdf").write_bytes(r.content)
    text, sizes = pdf_text(r.content)
    squeezed = flat(text)

    assert set(sizes) == {A4_PT}
    assert len(sizes) >= 3
    assert "storage box A (serial 4103)" in squeezed and "Profile: fragile" in squeezed
    assert f"page 1 of {len(sizes)}" in text
    sha = hashlib.sha256(trip_dump["image"]).hexdigest()
    assert sha == hashlib.sha256(raw).hexdigest() == dump["sha256"]
    assert sha in squeezed
    assert f"{len(trip_dump['image']):,} bytes" in squeezed
    assert f"Verdict: {trip['verdict'].upper()}" in squeezed
    assert events, "the simulated trip has events"
    for i, e in enumerate(events):
        assert f"E{i + 1} " in squeezed
        assert flat(e["label"]) in squeezed, e["label"]
    n_severe = sum(1 for e in events if e["severity"] == "high")
    assert n_severe > 0
    assert squeezed.count("on the trip map)") == n_severe  # one section per severe event
    assert re.search(r"calibration id \d+, version 1, installed", squeezed)  # the demo calibrates its boards
    assert "accelerometer residual max" in squeezed
    assert "flash format version 2" in squeezed


def test_us_letter_and_refusals(trip_dump):
    client, dump_id = trip_dump["client"], trip_dump["dump_id"]
    r = client.get(f"/api/dumps/{dump_id}/report.pdf", params={"paper": "letter"})
    assert r.status_code == 200
    _, sizes = pdf_text(r.content)
    assert set(sizes) == {LETTER_PT}
    assert client.get(f"/api/dumps/{dump_id}/report.pdf", params={"paper": "a3"}).status_code == 422
    assert client.get("/api/dumps/999999/report.pdf").status_code == 404
    assert (
        client.get(f"/api/dumps/{dump_id}/report.pdf", params={"profile": "nope"}).status_code == 422
    )  # not one of the schema's names


def test_cli_twice_gives_the_same_content_and_a_new_calibration_changes_its_block(trip_dump, tmp_path):
    data_dir = str(trip_dump["data_dir"])
    dump_id = trip_dump["dump_id"]
    runner = CliRunner()
    texts = []
    for name in ("a.pdf", "b.pdf"):
        res = runner.invoke(cli, ["report", str(dump_id), "--out", str(tmp_path / name), "--data-dir", data_dir])
        assert res.exit_code == 0, res.output
        texts.append(flat(pdf_text((tmp_path / name).read_bytes())[0]))
    made = re.compile(r"report made \S+")
    assert made.sub("", texts[0]) == made.sub("", texts[1])

    from fusion.calibration import Calibration

    client = trip_dump["client"]
    serial = client.get(f"/api/dumps/{dump_id}").json()["board_serial"]
    cal = json.loads(Calibration.identity(serial).to_json())
    cal["notes"] = {"mag": {"residual_rms_ut": 0.42}}
    r = client.put(f"/api/boards/{serial}/calibration", json=cal)
    assert r.status_code in (200, 201), r.text
    process_queue(trip_dump["settings"])
    res = runner.invoke(cli, ["report", str(dump_id), "--out", str(tmp_path / "c.pdf"), "--data-dir", data_dir])
    assert res.exit_code == 0, res.output
    after = flat(pdf_text((tmp_path / "c.pdf").read_bytes())[0])
    assert re.search(r"version 1, installed", texts[0]) and not re.search(r"version 1, installed", after)
    assert re.search(r"calibration id \d+, version 2, installed", after)
    assert "magnetometer rms 0.42 µT" in after


def test_cli_errors(trip_dump, tmp_path):
    res = CliRunner().invoke(
        cli, ["report", "424242", "--out", str(tmp_path / "x.pdf"), "--data-dir", str(trip_dump["data_dir"])]
    )
    assert res.exit_code == 4
    assert "no dump" in res.output or "424242" in res.output


def test_figures_say_what_kind_of_figure_they_are():
    saturated = {
        "kind": "shock",
        "source": "burst",
        "rate_hz": 200.0,
        "quality": "saturated",
        "lower_bound": True,
        "peak_g": 2.63,
        "peak_dynamic_g": 2.41,
        "duration_ms": 65.0,
        "delta_v_mps": 0.4,
        "saturated_ms": 55.0,
        "face": "front (+X)",
    }
    words = report_content.event_figures(saturated)
    assert "peak >= 2.63 g" in words and "not a measured peak" in words and "struck face front (+X)" in words
    from_records = {
        "kind": "tilt",
        "source": "records",
        "rate_hz": 5.0,
        "max_tilt_deg": 91.2,
        "duration_s": 13.0,
        "upside_down": False,
        "tip_over": True,
        "side_up": "left (+Y)",
    }
    words = report_content.event_figures(from_records)
    assert "max 91°" in words and "indicative (5 Hz records)" in words and "tipped over" in words


def test_local_time_is_the_zone_at_the_place():
    place = {"lat_deg": 37.87, "lon_deg": 112.55}
    assert report_content.local_words(1781917627638.0, place).endswith("CST (Asia/Shanghai)")
    assert report_content.local_words(1781917627638.0, {"lat_deg": 52.52, "lon_deg": 13.40}).endswith(
        "CEST (Europe/Berlin)"
    )
    assert report_content.local_words(None, place) == ""


def test_the_map_draws_the_dashboards_basemap_near_the_trip():
    """The vendored Natural Earth arcs near a coast and a border, and the largest towns."""
    from backend.report import basemap

    vendored = Path(__file__).resolve().parents[2] / "frontend" / "vendor" / "basemap"
    shanghai = basemap.lines_near(vendored, (30.5, 32.0), (120.5, 122.5))
    assert shanghai, "the Yangtze delta's coastline"
    for lat, lon in shanghai:  # each arc crosses the box
        assert lat.max() >= 30.5 and lat.min() <= 32.0 and lon.max() >= 120.5 and lon.min() <= 122.5
    assert basemap.places_near(vendored, (30.5, 32.0), (120.5, 122.5))[0][2] == "Shanghai"
    assert basemap.lines_near(vendored, (0.0, 0.5), (-30.0, -29.5)) == []  # the open Atlantic
    assert basemap.lines_near(None, (30.5, 32.0), (120.5, 122.5)) == []
