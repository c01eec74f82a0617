"""The trip report of a dump: a PDF that stands as evidence of what happened to a shipment.

Everything in it is read from the store: the stored trip and its events with their reviews
(usecases.trips), the dump's row and parse report, the calibration the trip was fused with, the
recordings' series. Nothing is detected or fused again, so the report says what the dashboard
says, and the same dump and calibration give the same report.
"""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime
from importlib import metadata

import numpy as np

from backend.errors import Invalid
from backend.permissions import Actor, Resource
from backend.usecases import trips
from backend.usecases.bursts import dump_bursts
from backend.usecases.context import App
from transport.orientation import tilt_deg

SERIES_POINTS = 4000  # per recording: a printed chart has about 1,500 dots across


def _mrec_version() -> str:
    try:
        return metadata.version("mrec")
    except metadata.PackageNotFoundError:
        return "unknown"


def _series(app: App, actor: Actor, view: trips.TripView):
    """The trip's speed, tilt and track on the trip clock, every segment joined."""
    from backend.report import TripSeries
    from backend.usecases.recordings import read_series

    parts = []
    for seg in view.trip.get("segments") or []:
        if seg.get("recording_id") is None:
            continue
        data, *_ = read_series(
            app,
            actor,
            int(seg["recording_id"]),
            ["speed_mps", "roll_deg", "pitch_deg", "lat_deg", "lon_deg"],
            points=SERIES_POINTS,
        )
        t = data["t_s"]
        if t.size == 0:
            continue
        trip_t = float(seg["start_s"]) + (t - float(seg.get("t0_recording_s", t[0])))
        parts.append((trip_t, data))
    if not parts:
        empty = np.zeros(0)
        return TripSeries(empty, empty, empty, empty, empty, [])
    parts.sort(key=lambda p: float(p[0][0]))
    t = np.concatenate([p[0] for p in parts])
    col = {
        k: np.concatenate([p[1][k] for p in parts])
        for k in ("speed_mps", "roll_deg", "pitch_deg", "lat_deg", "lon_deg")
    }
    legs = view.report.legs
    starts = np.array([leg.start_s for leg in legs]) if legs else np.zeros(0)
    idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, max(len(legs) - 1, 0))
    modes = [legs[i].mode for i in idx] if legs else ["road"] * t.size
    return TripSeries(
        t, col["speed_mps"], tilt_deg(col["roll_deg"], col["pitch_deg"]), col["lat_deg"], col["lon_deg"], modes
    )


def _received_by(app: App, dump: dict) -> str | None:
    """Who uploaded or downloaded the dump, from the audit log (None before accounts existed)."""
    entry = app.store.accounts.first_audit("dump.upload", f"dump {dump['id']}")
    return None if entry is None else str(entry["actor"])


def _basemap_dir(app: App):
    """The dashboard's vendored Natural Earth basemap (frontend/vendor/basemap), if installed."""
    frontend = getattr(app.settings, "frontend_dir", None)
    return None if frontend is None else frontend / "vendor" / "basemap"


def _burst_for(bursts, event: dict, segments: dict[int, dict]):
    """The burst that holds a severe event's time, if the dump recorded one. A burst's trigger
    is on its segment's record clock (ticks from the segment's start tick); the trip clock is
    that plus the segment's place in the trip."""
    seg = segments.get(event.get("segment"))
    if seg is None or seg.get("start_tick") is None:
        return None
    best, best_dt = None, math.inf
    for b in bursts:
        if b.segment_index != event["segment"]:
            continue
        t0 = (
            float(seg["start_s"])
            - float(seg["t0_recording_s"])
            + b.trigger_s(int(seg["start_tick"]), float(seg["rate_hz"]))
        )
        t_ms = b.t_ms()
        lo, hi = t0 + t_ms[0] / 1000.0, t0 + t_ms[-1] / 1000.0
        dt = 0.0 if lo <= event["t_s"] <= hi else min(abs(event["t_s"] - lo), abs(event["t_s"] - hi))
        if dt < best_dt:
            best, best_dt = b, dt
    return best if best_dt <= 1.0 else None


def trip_report_pdf(
    app: App,
    actor: Actor,
    dump_id: int,
    *,
    paper: str = "a4",
    profile: str | None = None,
    made_at: datetime | None = None,
) -> bytes:
    """The dump's trip report as PDF bytes (A4 or US Letter)."""
    from backend.report import PAPERS, ReportInputs, build, typeset
    from backend.report import figures as fig

    app.permissions.require(actor, "dump.read", Resource("dump", dump_id))
    if paper not in PAPERS:
        raise Invalid(f"paper: one of {', '.join(PAPERS)}", code="bad_paper")
    view = trips.dump_trip(app, actor, dump_id, profile)
    dump = view.dump
    board = app.store.boards.get(int(dump["board_serial"])) if dump.get("board_serial") is not None else None
    calibration = (
        app.store.boards.get_calibration(int(view.trip["calibration_id"])) if view.trip.get("calibration_id") else None
    )
    if calibration is not None and isinstance(calibration.get("calibration"), str):
        calibration = dict(calibration, calibration=json.loads(calibration["calibration"]))
    events, reviews = [], {}
    for i, row in enumerate(view.events):
        detail = dict(row["detail"])
        detail["assessment"] = row.get("assessment") or {"severity": row["severity"], "verdict": row["verdict"]}
        events.append(detail)
        reviews[i] = {
            "reviewed": bool(row.get("reviewed")),
            "note": row.get("review_note") or "",
            "by": row.get("reviewed_by"),
            "at": row.get("reviewed_at"),
        }
    made_at = made_at or datetime.now(UTC).replace(microsecond=0)
    inputs = ReportInputs(
        dump=dump,
        board=board,
        trip={"report": view.report.as_dict(), "evaluation": view.evaluation.as_dict(), "events": events},
        calibration=calibration,
        reviews=reviews,
        received_by=_received_by(app, dump),
        mrec_version=_mrec_version(),
        fusion_settings={
            "path": "batch: forward filter and smoother over each segment (docs/fusion.md)",
            "airspeed": "measured (pitot fitted)"
            if board and board.get("measures_airspeed")
            else "not measured (no pitot)",
            "calibration applied": f"id {calibration['id']}" if calibration else "nominal datasheet values",
        },
        generated_utc=made_at.isoformat().replace("+00:00", "Z"),
    )
    content = build(inputs)
    content["sha256_short"] = dump["sha256"][:16]

    marked = [dict(e, kind_key=e["kind"], n=c["n"]) for e, c in zip(events, content["events"], strict=True)]
    series = _series(app, actor, view)
    report = inputs.trip["report"]
    figures = {
        "map.svg": fig.trip_map(series, marked, report.get("stops") or [], _basemap_dir(app)),
        "charts.svg": fig.trip_charts(series, report.get("environment"), report, marked),
    }
    segments = {}
    for s in view.trip.get("segments") or []:
        if s.get("recording_id") is not None:
            tick = app.store.recordings.get(int(s["recording_id"])).get("start_tick")
            segments[int(s["segment_index"])] = dict(s, start_tick=tick)
    bursts = dump_bursts(app, actor, dump_id) if content["severe_events"] else []
    for e in content["events"]:
        e["burst_svg"] = None
    for e in content["severe_events"]:
        b = _burst_for(bursts, events[e["index"]], segments)
        if b is not None:
            name = f"burst-{e['n']}.svg"
            acc = b.acc_mps2()[:, :3]
            figures[name] = fig.burst_chart(b.t_ms(), acc, float(b.range_g), f"{e['n']}: burst at {b.rate_hz:g} Hz")
            e["burst_svg"] = name
    return typeset(content, figures, paper=paper, made_at=made_at)
