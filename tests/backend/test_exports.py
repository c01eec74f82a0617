"""Exports as other tools read them (issue 15 items 9, 10, 19): exact integer times in CSV,
column types that do not drift between recordings, a GPX speed per point, valid GeoJSON for
a recording with fewer than two positions, and one file name scheme for every download."""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest
from backend_testkit import make_dump, process_queue, upload

from fusion.columns import FUSED_COLUMNS

GPX_NS = {"gpx": "http://www.topografix.com/GPX/1/1", "tpx": "http://www.garmin.com/xmlschemas/TrackPointExtension/v2"}


@pytest.fixture
def recs(client, settings):
    """Board 4301: a 1200-record segment (4 minutes at 5 Hz, GPS at 1 Hz) and a 3-record one (one fix)."""
    upload(client, make_dump(serial=4301, segments=(1200, 3)))
    assert process_queue(settings) == 1
    return sorted(client.get("/api/recordings").json(), key=lambda r: r["segment_index"])


def _csv(client, rec_id: int) -> pd.DataFrame:
    r = client.get(f"/api/recordings/{rec_id}/export.csv")
    assert r.status_code == 200
    return pd.read_csv(io.StringIO(r.text))


def test_csv_times_are_exact_integers(client, recs):
    rec = recs[0]
    table = _csv(client, rec["id"])
    assert table["utc_ms"].dtype == np.int64
    stored = client.get(f"/api/recordings/{rec['id']}/series", params={"fields": "utc_ms"}).json()
    assert table["utc_ms"].tolist() == [int(v) for v in stored["series"]["utc_ms"]]
    assert table["utc_ms"].nunique() == rec["n_samples"] == 1200  # 200 ms apart: every sample its own time
    assert np.all(np.diff(table["utc_ms"]) == 200)
    assert table["utc_ms"].iloc[0] == rec["start_utc_ms"]
    epoch = pd.Timestamp("1970-01-01", tz="UTC")
    assert ((pd.to_datetime(table["utc"]) - epoch) // pd.Timedelta(milliseconds=1)).tolist() == table["utc_ms"].tolist()
    assert table["t_s"].tolist() == pytest.approx(stored["t_s"], abs=1e-6)


def test_csv_column_types_are_the_same_in_every_recording(client, recs):
    """A column that happens to hold whole numbers (distance 0 at rest, airspeed 0) must still
    read as float, or a type-inferring reader makes it an integer in one file and not the next."""
    types = []
    for rec in recs:
        table = _csv(client, rec["id"])
        assert table.columns[-1] == "calibration_id" and table["calibration_id"].isna().all()  # uncalibrated
        floats = [c for c in table.columns if c not in ("utc", "utc_ms", "calibration_id")]
        assert set(floats) == set(FUSED_COLUMNS) - {"utc_ms"}
        types.append({c: str(table[c].dtype) for c in table.columns})
        assert {types[-1][c] for c in floats} == {"float64"}, types[-1]
    assert types[0] == types[1]


def test_gpx_has_a_speed_per_point(client, recs):
    r = client.get(f"/api/recordings/{recs[0]['id']}/export.gpx")
    root = ET.fromstring(r.content)
    points = root.findall(".//gpx:trkpt", GPX_NS)
    assert len(points) >= 230  # 1 Hz fixes over 4 minutes
    speeds = [float(p.find("gpx:extensions/tpx:TrackPointExtension/tpx:speed", GPX_NS).text) for p in points]
    assert speeds == pytest.approx([10.0] * len(points), abs=0.05)  # make_dump moves north at 10 m/s


def test_geojson_of_a_single_fix_is_valid(client, recs):
    """RFC 7946: a LineString needs two or more positions."""
    short = recs[1]
    doc = client.get(f"/api/recordings/{short['id']}/track.geojson").json()
    kinds = [f["geometry"]["type"] for f in doc["features"]]
    assert "LineString" not in kinds and kinds == ["Point"]
    assert doc["features"][0]["properties"]["n_points"] == 1
    for feature in client.get(f"/api/recordings/{recs[0]['id']}/track.geojson").json()["features"]:
        if feature["geometry"]["type"] == "LineString":
            assert len(feature["geometry"]["coordinates"]) >= 2


def test_every_download_is_named_for_its_recording(client, recs):
    rec_id = recs[0]["id"]
    for path, name in (
        ("export.csv", f"recording-{rec_id}.csv"),
        ("export.gpx", f"recording-{rec_id}.gpx"),
        ("track.geojson", f"recording-{rec_id}.geojson"),
    ):
        r = client.get(f"/api/recordings/{rec_id}/{path}")
        assert r.headers["content-disposition"] == f'attachment; filename="{name}"', path


def test_parquet_export_needs_no_decoding(client, recs, settings, tmp_path):
    """Issue 15 item 20: the samples in a form other tools read as they are (typed columns)."""
    import pyarrow.parquet as pq
    from typer.testing import CliRunner

    from backend.cli import app

    rec = recs[0]
    r = client.get(f"/api/recordings/{rec['id']}/export.parquet")
    assert r.status_code == 200 and r.headers["content-type"] == "application/vnd.apache.parquet"
    assert r.headers["content-disposition"] == f'attachment; filename="recording-{rec["id"]}.parquet"'
    table = pq.read_table(io.BytesIO(r.content))
    assert table.num_rows == rec["n_samples"] == 1200
    schema = {f.name: str(f.type) for f in table.schema}
    assert schema["utc_ms"] == "int64" and schema["utc"] == "timestamp[ms, tz=UTC]" and schema["t_s"] == "double"
    assert schema["roll_deg"] == "float" and schema["lat_deg"] == "double"
    assert set(schema) == set(FUSED_COLUMNS) | {"utc"}
    series = client.get(f"/api/recordings/{rec['id']}/series", params={"fields": "roll_deg,utc_ms,airspeed_mps"}).json()
    frame = table.to_pandas()
    assert frame["utc_ms"].tolist() == [int(v) for v in series["series"]["utc_ms"]]
    assert frame["roll_deg"].tolist() == pytest.approx(series["series"]["roll_deg"], abs=1e-6)
    assert frame["airspeed_mps"].isna().all()  # this board has no pitot: null, as in the series
    assert b"mrec.units" in table.schema.metadata

    out = tmp_path / "rec.parquet"
    r = CliRunner().invoke(
        app,
        [
            "export",
            str(rec["id"]),
            "--format",
            "parquet",
            "-o",
            str(out),
            "--fields",
            "roll_deg,speed_mps",
            "--data-dir",
            str(settings.data_dir),
        ],
        catch_exceptions=False,
    )
    assert r.exit_code == 0, r.output
    assert pq.read_table(out).column_names == ["t_s", "utc_ms", "utc", "roll_deg", "speed_mps"]


def test_the_data_model_recipe_reads_samples_from_sqlite(client, recs, settings):
    """docs/data-model.md's snippet for reading samples outside mrec, run as written."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "data-model.md").read_text()
    code = doc.split("```python\n", 1)[1].split("```", 1)[0]
    scope = {"DB_PATH": str(settings.db_path), "RECORDING_ID": recs[0]["id"]}
    exec(compile(code, "docs/data-model.md", "exec"), scope)
    series = client.get(f"/api/recordings/{recs[0]['id']}/series", params={"fields": "roll_deg"}).json()
    assert scope["columns"]["roll_deg"].tolist() == pytest.approx(series["series"]["roll_deg"], abs=1e-6)
    assert scope["columns"]["t_s"].tolist() == pytest.approx(series["t_s"], abs=1e-9)


def _marks(client, rec_id: int) -> dict:
    """What each export says about the recording's calibration."""
    import pyarrow.parquet as pq

    gpx = ET.fromstring(client.get(f"/api/recordings/{rec_id}/export.gpx").content)
    props = client.get(f"/api/recordings/{rec_id}/track.geojson").json()["features"][0]["properties"]
    meta = pq.read_schema(io.BytesIO(client.get(f"/api/recordings/{rec_id}/export.parquet").content)).metadata
    csv_ids = _csv(client, rec_id)["calibration_id"]
    return {
        "csv": None if csv_ids.isna().all() else sorted(set(csv_ids.astype(int))),
        "gpx": gpx.find(".//gpx:trk/gpx:desc", GPX_NS).text,
        "geojson": (props["calibrated"], props["calibration_id"], props["calibration"]),
        "parquet": meta[b"mrec.calibration"].decode(),
    }


def test_uncalibrated_data_is_marked_in_every_export_and_a_calibration_replaces_the_mark(client, settings, recs):
    """Issue 12: data fused on the datasheet's nominal values says so in the file itself."""
    import json

    from fusion.calibration import Calibration

    rec_id = recs[0]["id"]
    before = _marks(client, rec_id)
    assert before["csv"] is None  # its calibration_id column empty on every row
    assert before["gpx"].startswith("uncalibrated") and before["parquet"].startswith("uncalibrated")
    assert before["geojson"][:2] == (False, None) and before["geojson"][2].startswith("uncalibrated")
    trip_url = f"/api/dumps/{recs[0]['dump_id']}/trip"
    assert client.get(trip_url).json()["calibration_id"] is None  # the trip page's mark reads this

    cal = json.loads(Calibration.identity(4301).to_json())
    assert client.put("/api/boards/4301/calibration", json=cal).status_code == 200
    assert process_queue(settings) == 1  # the board's dump fused again with it
    (rec,) = [r for r in client.get("/api/recordings").json() if r["segment_index"] == 0]
    cid = rec["calibration_id"]
    assert cid is not None
    assert _marks(client, rec["id"]) == {
        "csv": [cid],
        "gpx": f"calibration {cid}",
        "geojson": (True, cid, f"calibration {cid}"),
        "parquet": f"calibration {cid}",
    }
    assert client.get(trip_url).json()["calibration_id"] == cid  # detected again on the calibrated data
