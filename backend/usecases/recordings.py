"""Recordings: list and read them, their fused series for display, their track and exports."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from backend import exports, intake
from backend.downsample import downsample
from backend.errors import BadRequest
from backend.permissions import Actor, Resource
from backend.store import COLUMN_DTYPES  # how precisely each column is stored
from backend.usecases.context import App
from fusion.columns import FUSED_COLUMNS


def fields_or_all(names: list[str] | None) -> list[str]:
    """The fused columns asked for, in order and once each (t_s is always sent), or all of
    them; an unknown name is a BadRequest listing the known ones."""
    if not names:
        return [c for c in FUSED_COLUMNS if c != "t_s"]
    unknown = [f for f in names if f not in FUSED_COLUMNS]
    if unknown:
        raise BadRequest(
            f"unknown field(s): {', '.join(map(repr, unknown))}", code="unknown_field", known=list(FUSED_COLUMNS)
        )
    return [f for f in dict.fromkeys(names) if f != "t_s"]


def damage_summary(rec: dict) -> dict:
    """A recording's damage in a few words for its header: is it damaged, how many records are
    missing, and a sentence per loss (gaps, cut before its end, first page lost, a live session
    the service stopped in the middle of)."""
    damage = rec.get("damage") or {}
    gaps = damage.get("gaps") or []
    missing = int(damage.get("missing_records") or sum(int(g.get("missing_records", 0)) for g in gaps))
    lost = []
    if missing:
        lost.append(f"{missing} record(s) missing in {len(gaps)} gap(s)" if gaps else f"{missing} record(s) missing")
    lost += intake.segment_losses({"segment_index": rec["segment_index"], "trigger": rec["trigger"], **damage})
    if damage.get("interrupted"):
        lost.append(damage.get("message") or "the service stopped before this live session was closed")
    if damage.get("crc_errors"):
        lost.append(f"{int(damage['crc_errors'])} frame(s) failed their CRC on the serial link")
    return {"damaged": bool(lost), "missing_records": missing, "lost": lost}


UNMEASURED = {"airspeed_mps": "max_airspeed_mps"}  # column: its summary figure, shown only if measured


def _measured(rec: dict) -> dict:
    """The recording as its board measures it: a board without a pitot (`measures_airspeed`
    false) has no airspeed, whatever its differential-pressure noise fused to. The stored
    numbers are kept, so turning the setting on shows them again."""
    rec["measures_airspeed"] = bool(rec.get("measures_airspeed"))
    if not rec["measures_airspeed"] and rec.get("summary"):
        rec["summary"] = {**rec["summary"], **{k: None for k in UNMEASURED.values() if k in rec["summary"]}}
    return rec


def _mask_unmeasured(rec: dict, data: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    if rec["measures_airspeed"]:
        return data
    return {k: (np.full(v.shape, np.nan) if k in UNMEASURED else v) for k, v in data.items()}


def list_recordings(
    app: App,
    actor: Actor,
    *,
    board_serial: int | None = None,
    dump_id: int | None = None,
    start_utc_ms: int | None = None,
    end_utc_ms: int | None = None,
    limit: int = 1000,
    offset: int = 0,
    oldest_first: bool = False,
) -> list[dict]:
    """Recordings overlapping [start_utc_ms, end_utc_ms], newest first (or in recorded order)."""
    app.permissions.require(actor, "recording.read", Resource("recording"))
    if actor.kind == "share":  # a share link's reader: the recordings it shares, at most a dump's
        shared = {i for k, i in actor.shared if k == "recording"}
        rows = app.store.recordings.list(board_serial=board_serial, dump_id=dump_id, limit=10_000)
        return [_measured(r) for r in rows if r["id"] in shared][offset : offset + limit]
    return [
        _measured(r)
        for r in app.store.recordings.list(
            board_serial=board_serial,
            dump_id=dump_id,
            start_utc_ms=start_utc_ms,
            end_utc_ms=end_utc_ms,
            limit=limit,
            offset=offset,
            oldest_first=oldest_first,
            fleet_ids=app.permissions.fleets(actor, "recording.read"),
        )
    ]


def get_recording(app: App, actor: Actor, recording_id: int) -> dict:
    app.permissions.require(actor, "recording.read", Resource("recording", recording_id))
    return _measured(app.store.recordings.get(recording_id))


def read_series(
    app: App,
    actor: Actor,
    recording_id: int,
    fields: list[str] | None = None,
    *,
    points: int | None = None,
    t_min_s: float | None = None,
    t_max_s: float | None = None,
) -> tuple[dict[str, np.ndarray], list[str], int, bool]:
    """The columns for display: (t_s and each field as float64, the fields, samples in the
    window at full resolution, downsampled?). With `points`, MinMax-LTTB to about that many."""
    app.permissions.require(actor, "recording.read", Resource("recording", recording_id))
    rec = _measured(app.store.recordings.get(recording_id))
    names = fields_or_all(fields)
    data = _mask_unmeasured(rec, app.store.recordings.read_series(recording_id, names, t_min_s, t_max_s))
    n_total = int(data["t_s"].shape[0])
    idx = downsample(data["t_s"], [data[f] for f in names], points) if points else None
    if idx is not None:
        data = {k: v[idx] for k, v in data.items()}
    return data, names, n_total, idx is not None


def track_geojson(app: App, actor: Actor, recording_id: int, points: int | None = None) -> dict:
    """The GPS track as a GeoJSON FeatureCollection."""
    app.permissions.require(actor, "recording.read", Resource("recording", recording_id))
    rec = app.store.recordings.get(recording_id)
    return exports.geojson_document(rec, app.store.recordings.read_series(recording_id, exports.TRACK_FIELDS), points)


def export_gpx(app: App, actor: Actor, recording_id: int) -> str:
    """The GPS fixes as a GPX 1.1 track."""
    app.permissions.require(actor, "recording.read", Resource("recording", recording_id))
    rec = app.store.recordings.get(recording_id)
    return exports.gpx_document(rec, app.store.recordings.read_series(recording_id, exports.TRACK_FIELDS))


def export_csv(app: App, actor: Actor, recording_id: int, fields: list[str] | None = None) -> Iterator[str]:
    """Every sample as CSV text chunks (read now, formatted lazily)."""
    app.permissions.require(actor, "recording.read", Resource("recording", recording_id))
    rec, names, data = _every_sample(app, recording_id, fields)
    return exports.csv_chunks(data, names, COLUMN_DTYPES, rec.get("calibration_id"))


def _every_sample(app: App, recording_id: int, fields: list[str] | None) -> tuple[dict, list[str], dict]:
    """(the recording, its fields, their columns with t_s and utc_ms) for an export."""
    rec = _measured(app.store.recordings.get(recording_id))
    names = fields_or_all(fields)
    data = app.store.recordings.read_series(recording_id, list(dict.fromkeys([*names, "utc_ms"])))
    return rec, names, _mask_unmeasured(rec, data)


def export_parquet(app: App, actor: Actor, recording_id: int, fields: list[str] | None = None) -> bytes:
    """Every sample as an Apache Parquet file (typed columns; no decoding needed elsewhere)."""
    app.permissions.require(actor, "recording.read", Resource("recording", recording_id))
    rec, names, data = _every_sample(app, recording_id, fields)
    return exports.parquet_document(rec, data, names, COLUMN_DTYPES, FUSED_COLUMNS)
