"""The trip report's words and tables, from what the store holds about one dump.

Everything a reader sees is formatted here, in Python, with its unit: the Typst template
(trip_report.typ) only lays it out, so a figure in the PDF is the figure this module wrote and a
test can find it by text. Input shapes are the stored ones: the trip as `mrec events --json`
writes it (report, evaluation, events), the dump and calibration rows, the reviews by event.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import UTC, datetime
from zoneinfo import ZoneInfo

SEVERE = ("high",)
VERDICT_WORDS = {"pass": "PASS", "fail": "FAIL", "undetermined": "UNDETERMINED"}
KIND_WORDS = {
    "shock": "shock",
    "drop": "drop",
    "tilt": "tilt",
    "temperature": "temperature",
    "pressure_altitude": "pressure altitude",
    "data": "data issue",
}


@dataclass
class ReportInputs:
    """What one trip report is made of; every part is read from the store, none recomputed."""

    dump: dict  # the dump row: id, sha256, size_bytes, received_at, source, filename, parse_report
    board: dict | None  # serial, name
    trip: dict  # {"report": TripReport.as_dict(), "evaluation": {...}, "events": [...]}
    calibration: dict | None  # the calibration row (id, version, created_at, calibration JSON)
    reviews: dict = field(default_factory=dict)  # event index in trip["events"] -> {reviewed, note, by, at}
    received_by: str | None = None  # who uploaded or downloaded it (once accounts exist)
    mrec_version: str = ""
    fusion_settings: dict = field(default_factory=dict)
    generated_utc: str = ""  # when the report was made, ISO 8601


def span_words(seconds: float) -> str:
    s = int(round(max(float(seconds), 0.0)))
    if s >= 86400:
        return f"{s // 86400} d {s // 3600 % 24} h {s // 60 % 60:02d} min"
    if s >= 3600:
        return f"{s // 3600} h {s // 60 % 60:02d} min"
    if s >= 60:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s} s"


def clock(t_s: float) -> str:
    """Trip time as h:mm:ss from the first record."""
    t = int(round(max(float(t_s), 0.0)))
    return f"{t // 3600:d}:{t // 60 % 60:02d}:{t % 60:02d}"


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def utc_words(utc_ms) -> str:
    if not _finite(utc_ms):
        return "no GPS time"
    return datetime.fromtimestamp(utc_ms / 1000.0, UTC).strftime("%Y-%m-%d %H:%M:%S UTC")


_tz_finder = None


def zone_at(lat_deg, lon_deg) -> str | None:
    """The IANA time zone at a place (timezonefinder's offline polygons), None at sea or unknown."""
    global _tz_finder
    if not (_finite(lat_deg) and _finite(lon_deg)):
        return None
    if _tz_finder is None:
        from timezonefinder import TimezoneFinder

        _tz_finder = TimezoneFinder()
    return _tz_finder.timezone_at(lng=float(lon_deg), lat=float(lat_deg))


def local_words(utc_ms, place: dict | None) -> str:
    if not _finite(utc_ms) or not place:
        return ""
    zone = zone_at(place.get("lat_deg"), place.get("lon_deg"))
    if not zone:
        return ""
    t = datetime.fromtimestamp(utc_ms / 1000.0, UTC).astimezone(ZoneInfo(zone))
    return f"{t.strftime('%Y-%m-%d %H:%M:%S')} {t.strftime('%Z') or ''} ({zone})".replace("  ", " ")


def place_words(place: dict | None) -> str:
    if not place:
        return "no position"
    lat, lon = place.get("lat_deg"), place.get("lon_deg")
    where = f"{abs(lat):.4f}°{'N' if lat >= 0 else 'S'} {abs(lon):.4f}°{'E' if lon >= 0 else 'W'}"
    if place.get("name"):
        near = f"near {place['name']}"
        if place.get("country_code"):
            near += f", {place['country_code']}"
        if _finite(place.get("distance_km")):
            near += f" ({place['distance_km']:.1f} km)"
        return f"{near}; {where}"
    return where


def _num(x, fmt: str, unit: str) -> str:
    if not _finite(x):
        return "n/a"
    return f"{format(x, fmt)}{unit}" if unit == "°" else f"{format(x, fmt)} {unit}"


def event_figures(e: dict) -> str:
    """Every figure an event has, with units, and what kind of figure it is."""
    kind = e["kind"]
    parts: list[str] = []
    if kind == "shock":
        bound = ">= " if e.get("lower_bound") else ""
        parts.append(f"peak {bound}{_num(e.get('peak_g'), '.2f', 'g')}")
        parts.append(f"dynamic {bound}{_num(e.get('peak_dynamic_g'), '.2f', 'g')}")
        parts.append(f"duration {_num(e.get('duration_ms'), '.0f', 'ms')}")
        parts.append(f"delta-v {bound}{_num(e.get('delta_v_mps'), '.2f', 'm/s')}")
        if e.get("lower_bound"):
            parts.append(f"saturated for {_num(e.get('saturated_ms'), '.0f', 'ms')}")
        if e.get("face"):
            parts.append(f"struck face {e['face']}")
    elif kind == "drop":
        parts.append(f"height {_num(e.get('height_m'), '.2f', 'm')}")
        parts.append(
            f"free fall {_num(1000.0 * e['fall_time_s'] if _finite(e.get('fall_time_s')) else None, '.0f', 'ms')}"
        )
        bound = ">= " if e.get("impact_lower_bound") else ""
        parts.append(f"impact {bound}{_num(e.get('impact_peak_g'), '.2f', 'g')}")
        if e.get("impact_face"):
            parts.append(f"landed on {e['impact_face']}")
    elif kind == "tilt":
        parts.append(f"max {_num(e.get('max_tilt_deg'), '.0f', '°')}")
        parts.append(f"for {span_words(e.get('duration_s') or 0.0)}")
        if e.get("upside_down"):
            parts.append("upside down")
        if e.get("tip_over"):
            parts.append("tipped over")
        if e.get("side_up"):
            parts.append(f"{e['side_up']} up")
    elif e.get("detail"):
        parts.append(str(e["detail"]))
    rate = e.get("rate_hz")
    if e.get("source") == "records" or (_finite(rate) and rate < 20):
        parts.append(f"indicative ({rate:g} Hz records)" if _finite(rate) else "indicative")
    elif _finite(rate):
        parts.append(f"from {e.get('source', 'samples')} at {rate:g} Hz")
    if e.get("quality") == "saturated" and kind == "shock":
        parts.append("the accelerometer's range was exceeded: not a measured peak")
    return "; ".join(parts)


def _orientation_words(o: dict | None) -> str:
    if not o:
        return "unknown"
    return (
        f"roll {o['roll_deg']:.1f}°, pitch {o['pitch_deg']:.1f}°, tilt {o['tilt_deg']:.1f}°, "
        f"{o.get('side_up') or '?'} up"
    )


def _attitude_rows(e: dict) -> list[list[str]]:
    """The box's attitude around the event, where the event knows it."""
    if e["kind"] == "tilt":
        return [["attitude at the largest angle", _orientation_words(e.get("at_max"))]] if e.get("at_max") else []
    rows = []
    if e.get("before"):
        rows.append(["attitude before", _orientation_words(e["before"])])
    if e.get("after"):
        rows.append(["attitude after", _orientation_words(e["after"])])
    return rows


def _review_words(review: dict | None) -> str:
    if not review:
        return "not reviewed"
    who = f" by {review['by']}" if review.get("by") else ""
    when = f" on {review['at'][:10]}" if review.get("at") else ""
    head = ("reviewed" if review.get("reviewed") else "not reviewed") + who + when
    return f"{head}: {review['note']}" if review.get("note") else head


def _profile_words(profile: dict) -> list[list[str]]:
    rows = [
        ["shock", f"{profile['shock_g']:g} g (peak, dynamic)"],
        ["drop", f"{profile['drop_m']:g} m"],
        ["tilt", f"{profile['tilt_deg']:g}°"],
        ["upside down", "allowed" if profile.get("upside_down_allowed") else "not allowed"],
        ["temperature", f"{profile['temp_min_c']:g} to {profile['temp_max_c']:g} °C"],
        ["pressure altitude", f"up to {profile['pressure_alt_max_m']:g} m"],
    ]
    return rows


def _leg_rows(report: dict) -> list[list[str]]:
    rows = []
    for leg in report.get("legs") or []:
        dist = leg.get("distance_m")
        rows.append(
            [
                leg["mode"],
                clock(leg["start_s"]),
                place_words(leg.get("start_place")) if leg.get("start_place") else "",
                place_words(leg.get("end_place")) if leg.get("end_place") else "",
                span_words(leg["duration_s"]),
                f"{dist / 1000.0:.1f} km" if _finite(dist) and dist > 0 else "",
            ]
        )
    return rows


def _distance_m(report: dict) -> float:
    return float(sum(leg["distance_m"] for leg in report.get("legs") or [] if _finite(leg.get("distance_m"))))


def _evidence(inputs: ReportInputs) -> list[list[str]]:
    d = inputs.dump
    pr = d.get("parse_report") or {}
    salvage = pr.get("salvage") or {}
    versions = pr.get("format_versions") or []
    how = {"upload": "uploaded", "serial": "downloaded from the board over its serial port"}.get(
        d.get("source"), str(d.get("source"))
    )
    if inputs.received_by:
        how += f" by {inputs.received_by}"
    if d.get("filename"):
        how += f" as {d['filename']}"
    damage = "complete: nothing lost" if salvage.get("complete", True) else "; ".join(salvage.get("lost") or [])
    warnings = "; ".join(salvage.get("warnings") or []) or "none"
    rows = [
        ["raw dump SHA-256", d["sha256"]],
        ["raw dump size", f"{d['size_bytes']:,} bytes"],
        ["received", f"{d['received_at']}, {how}"],
        ["flash format version", ", ".join(str(v) for v in versions) or "unknown"],
        [
            "parse",
            f"{pr.get('n_segments', '?')} segment(s), {pr.get('n_records', '?')} record(s), "
            f"{pr.get('pages_total', '?')} of {pr.get('pages_expected', '?')} pages",
        ],
        ["damage", damage],
        ["parser warnings", warnings],
    ]
    cal = inputs.calibration
    if cal is None:
        rows.append(["calibration", "none installed: nominal datasheet values (uncalibrated data)"])
    else:
        rows.append(["calibration", f"id {cal['id']}, version {cal['version']}, installed {cal['created_at']}"])
        rows.append(["calibration fit", calibration_fit_words(cal.get("calibration") or {})])
    rows.append(["mrec version", inputs.mrec_version or "unknown"])
    for name, value in inputs.fusion_settings.items():
        rows.append([f"fusion: {name}", str(value)])
    rows.append(["detection", detection_words((inputs.trip.get("report") or {}).get("config") or {})])
    rows.append(["report made", inputs.generated_utc or "unknown"])
    return rows


def detection_words(config: dict) -> str:
    """The detection levels a reader weighs the events by; every setting is in the appendix."""
    shock, tilt, motion = config.get("shock") or {}, config.get("tilt") or {}, config.get("motion") or {}
    words = []
    if _finite(shock.get("detect_g")):
        words.append(f"a shock is |a - g| above {shock['detect_g']:g} g")
    if _finite(shock.get("free_fall_g")) and _finite(shock.get("free_fall_min_s")):
        words.append(
            f"a fall is |a| below {shock['free_fall_g']:g} g for {1000 * shock['free_fall_min_s']:.0f} ms or more"
        )
    if _finite(tilt.get("detect_deg")) and _finite(tilt.get("min_s")):
        words.append(f"a tilt is more than {tilt['detect_deg']:g}° from upright for {tilt['min_s']:g} s or more")
    if _finite(motion.get("stop_min_s")):
        words.append(f"a stop is {motion['stop_min_s']:g} s or more at rest")
    return "; ".join(words) + ("; every setting in the appendix" if config else "") or "default settings"


def settings_rows(config: dict, prefix: str = "") -> list[list[str]]:
    """Every detection setting, flattened (`shock.detect_g 1.5`), for the appendix."""
    rows = []
    for key in sorted(config):
        value = config[key]
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            rows += settings_rows(value, f"{name}.")
        elif isinstance(value, (list, tuple)):
            rows.append([name, " to ".join(f"{v:g}" if _finite(v) else str(v) for v in value)])
        else:
            rows.append([name, f"{value:g}" if _finite(value) else str(value)])
    return rows


def calibration_fit_words(cal: dict) -> str:
    """The fit's residuals as the calibration's notes hold them (mrec calibrate writes them)."""
    notes = cal.get("notes") or {}
    words = []
    acc = notes.get("accel") if isinstance(notes.get("accel"), dict) else {}  # fusion/calibration/calibrate.py
    if acc.get("residual_deg"):
        words.append(f"accelerometer residual max {max(acc['residual_deg']):.3f}°")
    mag = notes.get("mag") if isinstance(notes.get("mag"), dict) else {}
    if _finite(mag.get("residual_rms_ut")):
        words.append(f"magnetometer rms {mag['residual_rms_ut']:.2f} µT")
    gyro = notes.get("gyro") if isinstance(notes.get("gyro"), dict) else {}
    if gyro.get("residuals_deg"):
        flat = [abs(v) for row in gyro["residuals_deg"] for v in row]
        words.append(f"gyro residual max {max(flat):.2f}°")
    acc_j = (cal.get("acc") or {}).get("J")
    if acc_j:
        words.append("accelerometer J diagonal " + ", ".join(f"{acc_j[i][i]:.5f}" for i in range(3)))
    return "; ".join(words) or "no fit figures recorded with this calibration"


def build(inputs: ReportInputs) -> dict:
    """The report's content as plain strings and tables (JSON for the template)."""
    report = inputs.trip["report"]
    evaluation = inputs.trip["evaluation"]
    events = inputs.trip["events"]
    profile = evaluation["profile"]
    board = inputs.board or {}
    counts = evaluation.get("counts") or {}
    verdict = evaluation.get("verdict") or "undetermined"

    numbered = []
    for i, e in enumerate(events):
        a = e.get("assessment") or {}
        numbered.append(
            {
                "n": f"E{i + 1}",
                "index": i,
                "kind": KIND_WORDS.get(e["kind"], e["kind"]),
                "severity": a.get("severity", ""),
                "verdict": VERDICT_WORDS.get(a.get("verdict", ""), a.get("verdict", "")),
                "trip_time": clock(e["t_s"]),
                "utc": utc_words(e.get("utc_ms")),
                "local": local_words(e.get("utc_ms"), e.get("place")),
                "place": place_words(e.get("place")),
                "label": e.get("label") or "",
                "figures": event_figures(e),
                "reason": a.get("reason", ""),
                "review": _review_words(inputs.reviews.get(i)),
                "severe": a.get("severity") in SEVERE,
                "attitude": _attitude_rows(e),
            }
        )
    failed = [e for e in numbered if e["verdict"] == "FAIL"]
    start_place = next((s.get("place") for s in report.get("stops") or [] if s.get("place")), None)
    start_utc = report.get("start_utc_ms")
    end_utc = start_utc + 1000.0 * report["duration_s"] if _finite(start_utc) else None
    excursions = [
        f"{x['kind']}: {x['extreme']:.0f} {x['unit']} beyond {x['limit']:g} {x['unit']} for {span_words(x['duration_s'])}"
        for x in evaluation.get("excursions") or []
    ]
    return {
        "title": f"Trip report: dump {inputs.dump['id']}",
        "board": f"{board.get('name') or 'unnamed board'} (serial {board.get('serial', '?')})",
        "verdict": VERDICT_WORDS.get(verdict, verdict.upper()),
        "verdict_reason": (
            f"{len(failed)} event(s) failed the profile: "
            + ", ".join(f"{e['n']} {e['kind']} {e['label']}" for e in failed)
            if failed
            else ("no event failed the profile" if verdict == "pass" else "some figures could not be judged")
        ),
        "counts": (
            f"{counts.get('high', 0)} high, {counts.get('medium', 0)} medium, {counts.get('low', 0)} low severity; "
            f"{counts.get('excursions', 0)} excursion(s); {counts.get('info', 0)} data issue(s)"
        ),
        "excursions": excursions,
        "profile_name": profile["name"],
        "profile_description": profile.get("description", ""),
        "profile_rows": _profile_words(profile),
        "summary_rows": [
            ["start", f"{utc_words(start_utc)}" + (f"; {local_words(start_utc, start_place)}" if start_place else "")],
            ["end", utc_words(end_utc)],
            ["duration", f"{span_words(report['duration_s'])} ({span_words(report['recorded_s'])} recorded)"],
            ["distance", f"{_distance_m(report) / 1000.0:.1f} km (fused GPS track)"],
            ["segments", f"{len(report.get('segments') or [])} recorded segment(s)"],
            ["stops", f"{len(report.get('stops') or [])}"],
        ],
        "legs": _leg_rows(report),
        "events": numbered,
        "severe_events": [e for e in numbered if e["severe"]],
        "evidence": _evidence(inputs),
        "settings": settings_rows(report.get("config") or {}),
        "check": (
            f"Fetch the raw dump (GET /api/dumps/{inputs.dump['id']}/raw) and check its SHA-256 against the one "
            "above; `mrec report` on the same dump and calibration gives the same figures."
        ),
        "generated": inputs.generated_utc,
    }
