"""A board's calibrations over time: every version with its fit figures, whether one is due,
rolling back to an earlier version, and what changed between two versions.

The versions are the store's calibration rows (never edited); a roll back installs a copy of
the chosen version as a new version through `install_calibration`, so the history stays a
straight line that says what happened, and the board's dumps are reprocessed as for any new
calibration.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime, timedelta

import numpy as np

from backend.errors import Conflict, NotFound
from backend.permissions import Actor, Resource
from backend.usecases.calibrations import install_calibration
from backend.usecases.context import App

PARTS = ("acc", "gyro", "mag")


def _doc(row: dict) -> dict:
    doc = row["calibration"]
    return json.loads(doc) if isinstance(doc, str) else doc


def _max_abs(values) -> float | None:
    a = np.abs(np.asarray(values, float)) if values is not None else np.zeros(0)
    a = a[np.isfinite(a)]
    return float(a.max()) if a.size else None


def fit_figures(doc: dict) -> dict:
    """The fit's residuals and verdicts as `mrec calibrate` recorded them in the notes (None
    where a part was not fitted: an installed file may carry no notes at all)."""
    notes = doc.get("notes") or {}
    accel = notes.get("accel") or {}
    gyro = notes.get("gyro") or {}
    mag = notes.get("mag") or {}
    return {
        "acc_residual_max_deg": _max_abs(accel.get("residual_deg")),
        "acc_face_error_max_deg": _max_abs(accel.get("face_error_deg")),
        "gyro_residual_max_deg": _max_abs(gyro.get("residuals_deg")),
        "gyro_bias_dps": gyro.get("bias_dps"),
        "mag_residual_rms_ut": mag.get("residual_rms_ut"),
        "temp_c": notes.get("temp_c"),
        "verdict": notes.get("verdict"),
        "method": notes.get("method"),
    }


def _version(row: dict, current_id: int | None) -> dict:
    doc = _doc(row)
    parts = {p: {"J": (doc.get(p) or {}).get("J"), "E": (doc.get(p) or {}).get("E")} for p in PARTS}
    return {
        "id": int(row["id"]),
        "version": int(row["version"]),
        "created_at": row["created_at"],
        "note": row.get("note") or "",
        "current": row["id"] == current_id,
        "parts": parts,
        "fit": fit_figures(doc),
    }


def calibration_status(current: dict | None, interval_days: float, now: datetime | None = None) -> dict:
    """never (no calibration: nominal datasheet values), due (older than the interval) or ok."""
    if current is None:
        return {"state": "never", "calibrated_at": None, "due_at": None, "interval_days": interval_days}
    made = datetime.fromisoformat(current["created_at"].replace("Z", "+00:00"))
    due = made + timedelta(days=interval_days)
    state = "due" if (now or datetime.now(UTC)) >= due else "ok"
    return {
        "state": state,
        "calibrated_at": current["created_at"],
        "due_at": due.isoformat().replace("+00:00", "Z"),
        "interval_days": interval_days,
    }


def interval_days(app: App, fleet_interval_days: float | None) -> float:
    """A fleet's calibration interval: its own, else the service's calibration_interval_days."""
    return float(app.settings.calibration_interval_days if fleet_interval_days is None else fleet_interval_days)


def summary_status(app: App, summary: dict) -> dict:
    """The status of a board summary row (store.boards.summaries) by its fleet's interval."""
    current = None if summary["calibration_id"] is None else {"created_at": summary["calibrated_at"]}
    return calibration_status(current, interval_days(app, summary["fleet_calibration_interval_days"]))


def calibration_history(app: App, actor: Actor, serial: int) -> dict:
    """Every calibration version of a board, oldest first, with its fit figures and status (due
    by its fleet's interval)."""
    app.permissions.require(actor, "board.read", Resource("board", serial))
    board = app.store.boards.get(serial)
    current = app.store.boards.current_calibration(board["id"])
    rows = app.store.boards.calibrations(board["id"])
    interval = interval_days(app, app.store.accounts.get_fleet(board["fleet_id"])["calibration_interval_days"])
    return {
        "board_serial": serial,
        "status": calibration_status(current, interval),
        "versions": [_version(r, None if current is None else current["id"]) for r in rows],
    }


def _row(app: App, serial: int, version: int) -> dict:
    board = app.store.boards.get(serial)
    for r in app.store.boards.calibrations(board["id"]):
        if int(r["version"]) == version:
            return r
    raise NotFound(f"board {serial} has no calibration version {version}")


def roll_back(app: App, actor: Actor, serial: int, version: int, *, reprocess: bool = True) -> tuple[dict, list[int]]:
    """Make an earlier version current again, as a new version (a copy) that says so."""
    app.permissions.require(actor, "board.calibrate", Resource("board", serial))
    old = _row(app, serial, version)
    current = app.store.boards.current_calibration(app.store.boards.get(serial)["id"])
    if current is not None and int(current["version"]) == version:
        raise Conflict(f"version {version} is already board {serial}'s current calibration", code="already_current")
    doc = _doc(old)
    doc["notes"] = dict(doc.get("notes") or {}, rolled_back_from=version)
    return install_calibration(app, actor, serial, doc, note=f"roll back to version {version}", reprocess=reprocess)


def compare(app: App, actor: Actor, serial: int, version_a: int, version_b: int) -> dict:
    """What changed from version a to b: per part, the largest change of J (unitless) and of E
    (the part's unit), and the fit figures of both."""
    app.permissions.require(actor, "board.read", Resource("board", serial))
    a, b = _doc(_row(app, serial, version_a)), _doc(_row(app, serial, version_b))
    return {
        "board_serial": serial,
        "a": version_a,
        "b": version_b,
        "parts": part_changes(a, b),
        "fit_a": fit_figures(a),
        "fit_b": fit_figures(b),
    }


def part_changes(a: dict, b: dict) -> dict:
    """Per part, how J and E changed from calibration document a to b (a part a document
    lacks counts as the datasheet's: J = I, E = 0)."""
    parts = {}
    for p, unit in (("acc", "m/s^2"), ("gyro", "rad/s"), ("mag", "uT")):
        pa, pb = a.get(p) or {}, b.get(p) or {}
        ja, jb = np.asarray(pa.get("J", np.eye(3)), float), np.asarray(pb.get("J", np.eye(3)), float)
        ea, eb = np.asarray(pa.get("E", np.zeros(3)), float), np.asarray(pb.get("E", np.zeros(3)), float)
        parts[p] = {
            "J_max_change": float(np.max(np.abs(jb - ja))),
            "J_change": (jb - ja).tolist(),
            "E_max_change": float(np.max(np.abs(eb - ea))),
            "E_change": (eb - ea).tolist(),
            "E_unit": unit,
        }
    return parts
