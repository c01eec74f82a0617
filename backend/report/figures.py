"""The trip report's figures as SVG (matplotlib, drawn offline): the map, the trip's charts, and
each severe event's burst waveform.

Print first: every series differs by line style or marker as well as colour, events are
numbered (E1, E2, ... as in the event table), and the idle spans of a trip (days in a warehouse
between a few minutes of handling) are compressed on the time axis and labelled, so the
recorded minutes stay readable. Output is deterministic (fixed SVG ids, no date), so the same
inputs give the same PDF.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass

import numpy as np

from transport.model import G0_MPS2

MODE_STYLE = {  # leg mode -> (colour, line style); the style alone tells them apart in grey print
    "road": ("#1f5fa8", "-"),
    "ship": ("#0f7d6e", (0, (6, 2))),
    "air": ("#7a3fa0", (0, (1, 1.5))),
    "rail": ("#8a5a00", (0, (6, 2, 1, 2))),
    "handled": ("#b4501e", (0, (3, 1.5))),
    "lifted": ("#b4501e", (0, (1, 1))),
    "rest": ("#555555", "-"),
}
KIND_MARKER = {"shock": ("^", "#c0282d"), "drop": ("v", "#d2691e"), "tilt": ("s", "#6b4c9a"), "data": ("x", "#444444")}


@dataclass
class TripSeries:
    """One trip's samples in trip time (seconds from the first record), all segments joined."""

    t_s: np.ndarray
    speed_mps: np.ndarray
    tilt_deg: np.ndarray
    lat_deg: np.ndarray  # NaN without a fix
    lon_deg: np.ndarray
    mode: list[str] | None = None  # the leg mode at each sample (for the map's line styles)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "svg.hashsalt": "mrec-report",
            "svg.fonttype": "path",
            "font.size": 8,
            "axes.grid": True,
            "grid.color": "#d0d0d0",
            "grid.linewidth": 0.5,
            "axes.spines.top": False,
            "axes.spines.right": False,
        }
    )
    return plt


def _svg(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": "mrec"}, bbox_inches="tight")
    fig.clf()
    import matplotlib.pyplot as plt

    plt.close(fig)
    return buf.getvalue()


class TimeAxis:
    """Trip time -> axis position with the long idle spans shrunk to `cap_s` each (labelled)."""

    def __init__(self, idle: list[dict], recorded_s: float):
        self.cap_s = max(0.03 * max(recorded_s, 1.0), 20.0)
        self.gaps = sorted(
            (float(i["start_s"]), float(i["end_s"]))
            for i in idle
            if float(i["end_s"]) - float(i["start_s"]) > self.cap_s
        )

    def __call__(self, t_s) -> np.ndarray:
        t = np.asarray(t_s, float)
        x = t.copy()
        for a, b in self.gaps:
            length = b - a
            inside = (t > a) & (t < b)
            x = np.where(t >= b, x - (length - self.cap_s), x)
            x = np.where(inside, x - (t - a) + (t - a) / length * self.cap_s, x)
        return x

    def mark(self, ax, *, label: bool) -> None:
        from backend.report.content import span_words

        for a, b in self.gaps:
            xa = float(self(a))
            ax.axvspan(
                xa, xa + self.cap_s, facecolor="#eeeeee", hatch="///", edgecolor="#bbbbbb", linewidth=0, zorder=0
            )
            if label:
                ax.text(
                    xa + self.cap_s / 2,
                    0.5,
                    f"idle {span_words(b - a)}",
                    transform=ax.get_xaxis_transform(),
                    ha="center",
                    va="center",
                    fontsize=5,
                    color="#333333",
                    rotation=90,
                )

    def ticks(self, ax, t_end_s: float) -> None:
        from backend.report.content import clock

        x_end = float(self(t_end_s))
        step = _nice_step(x_end / 6.0)
        xs, labels = [], []
        t = 0.0
        while float(self(t)) <= x_end + 1e-9:
            if not any(a < t < b for a, b in self.gaps):
                xs.append(float(self(t)))
                labels.append(clock(t))
            t += step
            if len(xs) > 40:
                break
        ax.set_xticks(xs, labels)
        ax.set_xlim(0.0, x_end)


def _nice_step(raw_s: float) -> float:
    for s in (10, 30, 60, 120, 300, 600, 900, 1800, 3600, 7200, 10800, 21600, 43200, 86400):
        if s >= raw_s:
            return float(s)
    return 86400.0 * math.ceil(raw_s / 86400.0)


def _event_marks(ax, events: list[dict], axis: TimeAxis, *, numbers: bool) -> None:
    last_x = -math.inf
    x_span = max(ax.get_xlim()[1] - ax.get_xlim()[0], 1.0)
    for e in sorted(events, key=lambda e: e["t_s"]):
        marker, colour = KIND_MARKER.get(e["kind_key"], ("o", "#333333"))
        x = float(axis(e["t_s"]))
        ax.axvline(x, color=colour, linewidth=0.6, linestyle=":", zorder=1)
        ax.plot(
            [x], [1.0], marker=marker, color=colour, markersize=4, transform=ax.get_xaxis_transform(), clip_on=False
        )
        if numbers and x - last_x > 0.025 * x_span:  # crowded numbers are left to the table
            ax.text(x, 1.06, e["n"], transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=5)
            last_x = x


def trip_charts(series: TripSeries, environment: dict | None, report: dict, events: list[dict]) -> bytes:
    """Speed, tilt, pressure altitude and temperature over the trip, events marked (one SVG)."""
    plt = _pyplot()
    axis = TimeAxis(report.get("idle") or [], float(report.get("recorded_s") or report["duration_s"]))
    panels = [("ground speed (m/s)", "speed"), ("tilt from upright (deg)", "tilt")]
    if environment and environment.get("t_s"):
        panels += [("pressure altitude (m)", "alt"), ("temperature (°C)", "temp")]
    fig, axes = plt.subplots(len(panels), 1, figsize=(6.7, 1.55 * len(panels)), sharex=True)
    axes = np.atleast_1d(axes)
    x = axis(series.t_s)
    breaks = np.flatnonzero(np.diff(series.t_s) > 5.0) + 1  # no line across an idle span
    axis.ticks(axes[-1], float(report["end_s"]))
    for i, (ax, (label, key)) in enumerate(zip(axes, panels, strict=True)):
        if key in ("speed", "tilt"):
            y = series.speed_mps if key == "speed" else series.tilt_deg
            for xs, ys in zip(np.split(x, breaks), np.split(y, breaks), strict=True):
                ax.plot(xs, ys, color="#1f5fa8" if key == "speed" else "#6b4c9a", linewidth=0.7)
        else:
            te = np.asarray(environment["t_s"], float)
            lo_key, hi_key = (
                ("pressure_alt_min_m", "pressure_alt_max_m") if key == "alt" else ("temp_min_c", "temp_max_c")
            )
            lo = np.asarray(environment[lo_key], float)
            hi = np.asarray(environment[hi_key], float)
            xe = axis(te + 30.0)
            ax.fill_between(xe, lo, hi, color="#bbbbbb", step="mid", linewidth=0)
            ax.plot(xe, (lo + hi) / 2, color="#333333", linewidth=0.7, drawstyle="steps-mid")
        ax.set_ylabel(label)
        axis.mark(ax, label=i == 0)
        _event_marks(ax, events, axis, numbers=i == 0)
    axes[-1].set_xlabel("trip time (h:mm:ss from the first record; hatched: idle, compressed)")
    return _svg(fig)


def _local_xy(lat, lon, lat0, lon0):
    k = math.cos(math.radians(lat0))
    return (np.asarray(lon, float) - lon0) * k * 111.32, (np.asarray(lat, float) - lat0) * 110.57


def trip_map(series: TripSeries, events: list[dict], stops: list[dict], basemap_dir=None) -> bytes:
    """The track on a local equirectangular grid in km (north up), legs by style, events numbered,
    over the coastlines, borders and towns of the vendored basemap (backend/report/basemap.py)."""
    from backend.report import basemap

    plt = _pyplot()
    ok = np.isfinite(series.lat_deg) & np.isfinite(series.lon_deg)
    fig, ax = plt.subplots(figsize=(6.7, 4.2))
    if not ok.any():
        ax.text(0.5, 0.5, "no GPS position in this trip", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
        return _svg(fig)
    lat0 = float(np.nanmedian(series.lat_deg[ok]))
    lon0 = float(np.nanmedian(series.lon_deg[ok]))
    x, y = _local_xy(series.lat_deg, series.lon_deg, lat0, lon0)
    lat_ok, lon_ok = series.lat_deg[ok], series.lon_deg[ok]
    pad_lat = max(0.2 * float(np.ptp(lat_ok)), 0.02)
    pad_lon = max(0.2 * float(np.ptp(lon_ok)), 0.02)
    box = (
        (float(lat_ok.min()) - pad_lat, float(lat_ok.max()) + pad_lat),
        (float(lon_ok.min()) - pad_lon, float(lon_ok.max()) + pad_lon),
    )
    for lat, lon in basemap.lines_near(basemap_dir, *box):  # coastlines and borders
        bx, by = _local_xy(lat, lon, lat0, lon0)
        ax.plot(bx, by, color="#9a9a9a", linewidth=0.6, zorder=0)
    for lat, lon, name in basemap.places_near(basemap_dir, *box):
        px, py = _local_xy(lat, lon, lat0, lon0)
        ax.plot([px], [py], marker=".", color="#777777", markersize=3, zorder=0)
        ax.annotate(
            name, (float(px), float(py)), xytext=(2, -6), textcoords="offset points", fontsize=5, color="#555555"
        )
    modes = series.mode or ["road"] * len(x)
    seen: set[str] = set()
    start = 0
    for i in range(1, len(x) + 1):
        if i == len(x) or modes[i] != modes[start] or (i < len(x) and series.t_s[i] - series.t_s[i - 1] > 5.0):
            colour, style = MODE_STYLE.get(modes[start], ("#333333", "-"))
            label = modes[start] if modes[start] not in seen else None
            seen.add(modes[start])
            sl = slice(start, i)
            ax.plot(x[sl], y[sl], color=colour, linestyle=style, linewidth=1.2, label=label)
            start = i
    for s in stops:
        p = s.get("place")
        if p:
            sx, sy = _local_xy(p["lat_deg"], p["lon_deg"], lat0, lon0)
            ax.plot(
                [sx], [sy], marker="o", markerfacecolor="white", markeredgecolor="#333333", markersize=5, linestyle=""
            )
    placed = [
        (e, *_local_xy(e["place"]["lat_deg"], e["place"]["lon_deg"], lat0, lon0)) for e in events if e.get("place")
    ]
    extent = max(float(np.nanmax(x) - np.nanmin(x)), float(np.nanmax(y) - np.nanmin(y)), 0.05)
    groups: list[list] = []  # events closer than 2 % of the map share one label
    for e, ex, ey in placed:
        marker, colour = KIND_MARKER.get(e["kind_key"], ("o", "#333333"))
        ax.plot([ex], [ey], marker=marker, color=colour, markersize=5, linestyle="")
        for g in groups:
            if math.hypot(float(ex) - g[1], float(ey) - g[2]) < 0.02 * extent:
                g[0].append(e["n"])
                break
        else:
            groups.append([[e["n"]], float(ex), float(ey)])
    for names, gx, gy in groups:
        label = ", ".join(names) if len(names) <= 3 else f"{names[0]} ... {names[-1]} ({len(names)} events)"
        ax.annotate(label, (gx, gy), xytext=(4, 4), textcoords="offset points", fontsize=6)
    ax.plot([], [], marker="o", markerfacecolor="white", markeredgecolor="#333333", linestyle="", label="stop")
    for kind, (marker, colour) in KIND_MARKER.items():
        if any(e["kind_key"] == kind for e in events):
            ax.plot([], [], marker=marker, color=colour, linestyle="", label=kind)
    (la, lb), (oa, ob) = box
    x0, y0 = _local_xy(la, oa, lat0, lon0)
    x1, y1 = _local_xy(lb, ob, lat0, lon0)
    ax.set_xlim(float(x0), float(x1))
    ax.set_ylim(float(y0), float(y1))
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"km east of {abs(lon0):.3f}°{'E' if lon0 >= 0 else 'W'}")
    ax.set_ylabel(f"km north of {abs(lat0):.3f}°{'N' if lat0 >= 0 else 'S'}")
    ax.legend(loc="best", fontsize=6, frameon=True)
    return _svg(fig)


def burst_chart(t_ms: np.ndarray, acc_mps2: np.ndarray, range_g: float | None, title: str) -> bytes:
    """A burst's accelerometer axes and |a| in g over ms from the trigger; the range drawn."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.7, 1.9))
    g = np.asarray(acc_mps2, float) / G0_MPS2
    for k, (name, style) in enumerate((("x", "-"), ("y", "--"), ("z", ":"))):
        ax.plot(t_ms, g[:, k], linestyle=style, linewidth=0.8, label=f"a{name}")
    ax.plot(t_ms, np.linalg.norm(g, axis=1), color="black", linewidth=1.0, label="|a|")
    peak = float(np.nanmax(np.abs(g))) if np.isfinite(g).any() else 0.0
    if range_g and peak > 0.5 * range_g:  # near the rail: draw it (a 200 g part's rail would flatten a 5 g burst)
        for sign in (1, -1):
            ax.axhline(sign * range_g, color="#c0282d", linewidth=0.6, linestyle="-.")
        ax.set_ylim(-1.25 * range_g, 1.25 * range_g)
        ax.text(t_ms[0], range_g, f"range ±{range_g:g} g", fontsize=6, va="bottom", ha="left", color="#c0282d")
    elif range_g:
        ax.text(t_ms[0], peak, f"range ±{range_g:g} g (off the chart)", fontsize=6, va="bottom", ha="left")
    ax.axvline(0.0, color="#555555", linewidth=0.6)
    ax.set_xlabel("time from the burst's trigger (ms)")
    ax.set_ylabel("specific force (g)")
    ax.set_title(title, fontsize=8)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=6, frameon=False)
    return _svg(fig)
