"""A trip's events in the formats other tools read: CSV and GeoJSON.

Pure formatting of the API's event models (as dicts), so that the CSV and the GeoJSON carry
the same columns: units in the names, UTC as exact integer milliseconds beside its ISO text,
the flags that say how a figure was obtained, and the review with its note.
"""

from __future__ import annotations

import csv
import io
import json

# (column, how to read it from an event dict); the order of the CSV's columns
COLUMNS: list[tuple[str, object]] = [
    ("event_id", lambda e: e["id"]),
    ("kind", lambda e: e["kind"]),
    ("severity", lambda e: e["severity"]),
    ("verdict", lambda e: e["verdict"]),
    ("t_trip_s", lambda e: e["t_s"]),
    ("utc_ms", lambda e: e["utc_ms"]),
    ("utc", lambda e: e["utc"]),
    ("recording_id", lambda e: e["recording_id"]),
    ("t_recording_s", lambda e: e["t_recording_s"]),
    ("segment_index", lambda e: e["segment_index"]),
    ("source", lambda e: e["source"]),
    ("rate_hz", lambda e: e["rate_hz"]),
    ("quality", lambda e: e["quality"]),
    ("indicative", lambda e: e["indicative"]),
    ("saturated", lambda e: e["saturated"]),
    ("label", lambda e: e["label"]),
    ("lat_deg", lambda e: (e["place"] or {}).get("lat_deg")),
    ("lon_deg", lambda e: (e["place"] or {}).get("lon_deg")),
    ("place_name", lambda e: (e["place"] or {}).get("name")),
    ("struck_face", lambda e: e["struck_face"]),
    ("peak_g", lambda e: e["peak_g"]),
    ("peak_dynamic_g", lambda e: e["peak_dynamic_g"]),
    ("peak_x_g", lambda e: (e["peak_axis_g"] or [None] * 3)[0]),
    ("peak_y_g", lambda e: (e["peak_axis_g"] or [None] * 3)[1]),
    ("peak_z_g", lambda e: (e["peak_axis_g"] or [None] * 3)[2]),
    ("pulse_duration_ms", lambda e: e["duration_ms"]),
    ("delta_v_mps", lambda e: e["delta_v_mps"]),
    ("saturated_ms", lambda e: e["saturated_ms"]),
    ("fall_time_s", lambda e: e["fall_time_s"]),
    ("height_m", lambda e: e["height_m"]),
    ("height_from_fall_m", lambda e: e["height_from_fall_m"]),
    ("height_from_dv_m", lambda e: e["height_from_dv_m"]),
    ("impact_delta_v_mps", lambda e: e["impact_delta_v_mps"]),
    ("impact_peak_g", lambda e: e["impact_peak_g"]),
    ("max_tilt_deg", lambda e: e["max_tilt_deg"]),
    ("tilt_duration_s", lambda e: e["duration_s"]),
    ("side_up", lambda e: e["side_up"]),
    ("upside_down", lambda e: e["upside_down"]),
    ("tip_over", lambda e: e["tip_over"]),
    ("reviewed", lambda e: e["review"]["reviewed"]),
    ("review_note", lambda e: e["review"]["note"]),
    ("reviewed_by", lambda e: e["review"]["reviewed_by"]),
    ("reviewed_at", lambda e: e["review"]["reviewed_at"]),
]
HEADER = [name for name, _ in COLUMNS]


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def event_record(e: dict) -> dict:
    """One event as the exports' flat record (values typed, None where not applicable)."""
    return {name: get(e) for name, get in COLUMNS}


def events_csv(events: list[dict]) -> str:
    """The events as CSV text (RFC 4180 quoting, so a note with commas or line breaks reads back)."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\r\n")
    w.writerow(HEADER)
    for e in events:
        w.writerow([_cell(v) for v in event_record(e).values()])
    return out.getvalue()


def events_geojson(events: list[dict], dump_id: int) -> str:
    """The events as an RFC 7946 FeatureCollection: a Point where the event has a place, else
    a null geometry (the event is still listed)."""
    features = []
    for e in events:
        rec = event_record(e)
        lat, lon = rec["lat_deg"], rec["lon_deg"]
        geometry = None if lat is None or lon is None else {"type": "Point", "coordinates": [lon, lat]}
        features.append({"type": "Feature", "id": e["id"], "geometry": geometry, "properties": rec})
    return json.dumps({"type": "FeatureCollection", "dump_id": dump_id, "features": features}, allow_nan=False)
