"""A recording in the formats other tools read: CSV (every fused column), GPX, GeoJSON.

Pure formatting of what backend/usecases/recordings.py read from the store, so the API
(.../export.csv, export.gpx, track.geojson) and `mrec export` give the same documents.
"""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime

import numpy as np

from backend.downsample import downsample
from backend.times import ms_to_iso

TRACK_FIELDS = [
    "utc_ms",
    "lat_deg",
    "lon_deg",
    "alt_m",
    "east_m",
    "north_m",
    "up_m",
    "speed_mps",
    "course_deg",
    "gps_valid",
]


UNCALIBRATED = "uncalibrated: nominal datasheet values (no calibration installed when fused)"


def calibration_words(rec: dict) -> str:
    """What a recording was fused with, as every export says it (issue 12: uncalibrated data is
    marked as such on every page and export)."""
    cid = rec.get("calibration_id")
    return UNCALIBRATED if cid is None else f"calibration {cid}"


def track(data: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The samples (TRACK_FIELDS) with a known position (fixes and the positions fusion bridged between them)."""
    ok = np.isfinite(data["lat_deg"]) & np.isfinite(data["lon_deg"])
    return {k: v[ok] for k, v in data.items()}


def geojson_document(rec: dict, data: dict[str, np.ndarray], points: int | None = None) -> dict:
    """The track line (lon, lat, alt) and its start and end points; `data`: TRACK_FIELDS of `rec`.

    RFC 7946 wants two or more positions in a LineString: a recording with one position is
    that one Point, one with none an empty collection."""
    recording_id = rec["id"]
    tr = track(data)
    if points and tr["t_s"].size > points:
        idx = downsample(tr["t_s"], [tr["east_m"], tr["north_m"]], points)
        tr = {k: v[idx] for k, v in tr.items()}
    coords = np.column_stack([tr["lon_deg"], tr["lat_deg"], np.nan_to_num(tr["alt_m"], nan=0.0)]).round(8).tolist()
    props = {
        "recording_id": recording_id,
        "board_serial": rec["board_serial"],
        "n_points": len(coords),
        "start_utc": ms_to_iso(rec["start_utc_ms"]),
        "end_utc": ms_to_iso(rec["end_utc_ms"]),
        "t_s": np.round(tr["t_s"], 3).tolist(),
        "calibration_id": rec.get("calibration_id"),
        "calibrated": rec.get("calibration_id") is not None,
        "calibration": calibration_words(rec),
    }
    if len(coords) == 1:
        return {
            "type": "FeatureCollection",
            "features": [
                {
                    "type": "Feature",
                    "geometry": {"type": "Point", "coordinates": coords[0]},
                    "properties": {**props, "kind": "only"},
                }
            ],
        }
    if not coords:
        return {"type": "FeatureCollection", "features": []}
    return {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "geometry": {"type": "LineString", "coordinates": coords}, "properties": props},
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": coords[0]},
                "properties": {"kind": "start"},
            },
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": coords[-1]},
                "properties": {"kind": "end"},
            },
        ],
    }


INTEGER_COLUMNS = ("utc_ms",)


def csv_cells(name: str, values: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """One column as CSV text: empty where unknown; utc_ms as exact integers; t_s to the
    microsecond; every other column the shortest text that reads back as the stored value
    (`dtype`: float32 or float64), always with a decimal point or an exponent, so a reader
    that guesses types makes every column a float in every file (a distance of 0 at rest
    printed "0" and read as an integer)."""
    a = np.asarray(values, dtype=np.float64)
    known = np.isfinite(a)
    if name in INTEGER_COLUMNS:
        cells = np.where(known, a, 0).astype(np.int64).astype(str)
    else:
        if name == "t_s":
            a = np.round(a, 6)
        cells = a.astype(dtype).astype(str)
    cells[~known] = ""
    return cells


CSV_CALIBRATION_COLUMN = "calibration_id"  # last: readers that take columns by position keep theirs


def csv_chunks(
    data: dict[str, np.ndarray],
    names: list[str],
    dtypes: dict[str, np.dtype],
    calibration_id: int | None = None,
    rows_per_chunk: int = 5000,
) -> Iterator[str]:
    """Format the columns lazily: a header, then one row per sample with utc as ISO 8601
    beside t_s. `data`: t_s, utc_ms and `names`; `dtypes`: how each column is stored. The last
    column is the calibration the recording was fused with, the same on every row: its id, or
    empty when it was fused on the datasheet's nominal values (uncalibrated). A column, not a
    comment line: every CSV reader reads it."""
    names = [n for n in names if n not in ("t_s", CSV_CALIBRATION_COLUMN)]
    calibration_cell = "" if calibration_id is None else str(int(calibration_id))

    def gen() -> Iterator[str]:
        yield ",".join(["t_s", "utc", *names, CSV_CALIBRATION_COLUMN]) + "\n"
        t, utc = data["t_s"], data["utc_ms"]
        for start in range(0, t.shape[0], rows_per_chunk):
            part = slice(start, start + rows_per_chunk)
            iso = [ms_to_iso(u) or "" for u in utc[part]]
            columns = [
                csv_cells("t_s", t[part], dtypes["t_s"]),
                iso,
                *(csv_cells(n, data[n][part], dtypes[n]) for n in names),
                [calibration_cell] * len(iso),
            ]
            yield "".join(",".join(row) + "\n" for row in zip(*columns))

    return gen()


# GPX 1.1 has no speed element (1.0 had one); Garmin's TrackPointExtension v2 carries it, in m/s,
# and is what Strava, GPSBabel and most track tools read.
TPX_NS = "http://www.garmin.com/xmlschemas/TrackPointExtension/v2"


def gpx_document(rec: dict, data: dict[str, np.ndarray]) -> str:
    """GPX 1.1: one track of the GPS fixes (bridged positions left out), with time, elevation,
    and speed in a TrackPointExtension."""
    import xml.etree.ElementTree as ET

    import gpxpy.gpx

    recording_id = rec["id"]
    tr = track(data)
    gpx = gpxpy.gpx.GPX()
    gpx.creator = "mrec"
    gpx.nsmap["gpxtpx"] = TPX_NS
    trk = gpxpy.gpx.GPXTrack(
        name=f"board {rec['board_serial']} recording {recording_id}", description=calibration_words(rec)
    )
    seg = gpxpy.gpx.GPXTrackSegment()
    valid = np.isfinite(tr["gps_valid"])
    keep = (tr["gps_valid"] > 0.5) if valid.any() else np.ones(tr["t_s"].shape, bool)
    for i in np.flatnonzero(keep):
        u, alt, spd = tr["utc_ms"][i], tr["alt_m"][i], tr["speed_mps"][i]
        point = gpxpy.gpx.GPXTrackPoint(
            latitude=float(tr["lat_deg"][i]),
            longitude=float(tr["lon_deg"][i]),
            elevation=float(alt) if np.isfinite(alt) else None,
            time=datetime.fromtimestamp(u / 1000.0, UTC) if np.isfinite(u) and u > 0 else None,
        )
        if np.isfinite(spd):
            ext = ET.Element(f"{{{TPX_NS}}}TrackPointExtension")
            ET.SubElement(ext, f"{{{TPX_NS}}}speed").text = f"{float(spd):.2f}"
            point.extensions.append(ext)
        seg.points.append(point)
    trk.segments.append(seg)
    gpx.tracks.append(trk)
    return gpx.to_xml(version="1.1")


def parquet_document(
    rec: dict, data: dict[str, np.ndarray], names: list[str], dtypes: dict[str, np.dtype], units: dict[str, str]
) -> bytes:
    """Every sample as an Apache Parquet file: one typed column per fused column (float32 or
    float64 as stored, null where unknown), utc_ms as int64 and utc as a UTC timestamp, the
    units and the recording in the schema's metadata. Reads in pandas, polars, DuckDB, Arrow
    and Spark with no decoding (the database keeps samples as BLOB chunks)."""
    import io as _io
    import json

    import pyarrow as pa
    import pyarrow.parquet as pq

    names = [n for n in names if n not in ("t_s", "utc_ms")]
    utc = np.asarray(data["utc_ms"], dtype=np.float64)
    known = np.isfinite(utc)
    utc_ms = pa.array(np.where(known, utc, 0).astype(np.int64), mask=~known)
    columns = {
        "t_s": pa.array(np.asarray(data["t_s"], dtype=np.float64)),
        "utc_ms": utc_ms,
        "utc": utc_ms.cast(pa.timestamp("ms", tz="UTC")),
    }
    for name in names:
        values = np.asarray(data[name], dtype=np.float64)
        columns[name] = pa.array(values.astype(dtypes[name]), mask=~np.isfinite(values))
    meta = {
        "mrec.recording": json.dumps(
            {
                k: rec.get(k)
                for k in (
                    "id",
                    "board_serial",
                    "board_name",
                    "dump_id",
                    "source",
                    "segment_index",
                    "trigger",
                    "start_utc_ms",
                    "end_utc_ms",
                    "rate_hz",
                    "n_samples",
                    "calibration_id",
                )
            }
        ),
        "mrec.calibration": calibration_words(rec),
        "mrec.units": json.dumps({c: units[c] for c in columns if c in units}),
    }
    table = pa.table(columns).replace_schema_metadata(meta)
    out = _io.BytesIO()
    pq.write_table(table, out, compression="zstd")
    return out.getvalue()
