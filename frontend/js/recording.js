// A recording's page: the paper's Figs 5-7 (trace, speed, roll) with pitch, heading and
// altitude, one shared time cursor and zoom, the board's segments on the time axis, and
// the viser 3D replay driven by the same cursor; the recording's events (shocks, drops, tilts)
// on the time axis and in a list, each replayed in 3D with its struck face; the event bursts
// as waveform charts; a chart of any stored series from the field picker.
// URL: #/recordings/<id>?t=..&from=..&to=..&event=..&burst=..&charts=acc,gyro
// The charts come from the fields table (fields.json), as on the live page.

import { api } from "./api.js";
import { esc, utc, duration, clock, num, latlon, plural, calibrationFact } from "./format.js";
import { TimeGroup, panelChart, traceChart, gridSizes, chartPanel, panelsHtml } from "./charts.js";
import { PANELS, TRACE, SHOWN_FIELDS, FIELD_CHARTS, formatValue, panelsFor, field, fieldChart } from "./fields.js";
import { burstChart, burstRow, burstFigures, burstReason } from "./burst_chart.js";
import { eventMarks, eventListHtml, paintSeverities, eventSpan, eventTitle, REPLAY_BEFORE_S, REPLAY_AFTER_S, ZOOM_MARGIN_S } from "./recording_events.js";
import { Viewer3D } from "./viewer3d.js";
import { canReview, wireReview } from "./review.js";
import { replaceParams } from "./url.js";
import { boardLabel } from "./fleet.js";
import { may } from "./roles.js";

/**
 * @typedef {import("./contract.js").Recording} Recording
 * @typedef {import("./contract.js").Damage} Damage
 * @typedef {import("./contract.js").Summary} Summary
 * @typedef {import("./contract.js").BurstInfo} BurstInfo
 * @typedef {import("./contract.js").Event} Event
 */

const EARTH_RADIUS_M = 6_371_008.8; // IUGG mean radius, as the service's stop means (backend/usecases/trips.py)
export const SERIES_POINTS = 3000; // per chart; the API downsamples (MinMax-LTTB) to about this
const SPEEDS = [0.5, 1, 2, 5, 10, 30, 60];

/** Why the board opened a segment (ingest/records.py Trigger): a colour and a letter each, so
 * the strip does not tell triggers apart by colour alone. */
export const TRIGGERS = {
  POWER_ON: { letter: "O", color: "#8d99ae", text: "power on" },
  MOTION: { letter: "M", color: "#7fa7e8", text: "motion" },
  SHOCK: { letter: "S", color: "#e57373", text: "shock" },
  TILT: { letter: "T", color: "#ffb74d", text: "tilt" },
  PRESSURE: { letter: "P", color: "#81c784", text: "pressure" },
  MANUAL: { letter: "H", color: "#ba68c8", text: "manual (by hand or over serial)" },
  SCHEDULE: { letter: "C", color: "#4db6ac", text: "schedule (clock)" },
};
const OTHER_TRIGGER = { letter: "?", color: "#bdbdbd", text: "other" };
/** @param {string} name */
export const triggerStyle = (name) => TRIGGERS[name] || { ...OTHER_TRIGGER, text: String(name).toLowerCase() };
const SEG_MIN_PX = 22;
const MIN_CHART_PX = 130; // a time chart (plot and its time axis) is never lower than this
const BURST_CHART_PX = 260; // the burst waveform's height, axes included
const LAST_AXIS_PX = 24; // the bottom chart's time axis has ticks and its label: this much more // a segment is never narrower than its letter

/** The header's line about what a damaged recording lost (damage_summary from the API).
 * @param {Recording["damage_summary"]} ds */
function damageHtml(ds) {
  if (!ds || !ds.damaged) return "";
  const head = ds.missing_records ? `Damaged: ${plural(ds.missing_records, "record")} missing` : "Damaged: part of this recording was lost";
  return `<div class="damage-note" id="rec-damage" role="status"><b>${esc(head)}</b>
    <ul>${ds.lost.map((line) => `<li>${esc(line)}</li>`).join("")}</ul></div>`;
}

/** Index of the sample nearest t in the sorted array ts. */
function nearestIndex(ts, t) {
  let lo = 0, hi = ts.length - 1;
  if (hi < 0) return -1;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (ts[mid] <= t) lo = mid;
    else hi = mid;
  }
  return Math.abs(ts[hi] - t) < Math.abs(ts[lo] - t) ? hi : lo;
}

/**
 * Mount the page of recording `match[1]`.
 * @param {HTMLElement} el
 * @param {{match: RegExpMatchArray, params: URLSearchParams}} route
 */
/** May whoever is signed in make share links of this recording? (an operator or admin of its fleet) @param {Recording} rec */
const canShare = (rec) => may("share.create", rec.fleet_id);

/** The Share… button: a read-only link for a week, shown once with its expiry.
 * @param {HTMLElement} el @param {number} id */
function wireShare(el, id) {
  const button = el.querySelector("#share-button");
  const out = /** @type {HTMLElement | null} */ (el.querySelector("#share-out"));
  if (!button || !out) return;
  button.addEventListener("click", async () => {
    out.hidden = false;
    out.textContent = "Making a link…";
    try {
      const share = await api.createShare("recording", id, 7 * 86400);
      out.innerHTML = `Read-only link until ${esc(utc(share.expires_at))} (an admin can revoke it):
        <input class="share-url" readonly value="${esc(share.url)}">`;
      /** @type {HTMLInputElement} */ (out.querySelector("input")).select();
    } catch (err) {
      out.textContent = err.message;
    }
  });
}

export async function mount(el, { match, params }) {
  const id = Number(match[1]);
  el.innerHTML = `<p class="muted">Loading recording ${id}…</p>`;
  // people may leave while a request is out: then `el` holds the next page, left alone
  const loading = el.firstElementChild;
  const gone = { dispose() {} };
  /** @type {Recording} */
  let rec;
  try {
    rec = await api.recording(id);
    if (!loading.isConnected) return gone;
  } catch (err) {
    if (!loading.isConnected) return gone;
    el.innerHTML = `<div class="empty"><h2>Recording ${id} is not available</h2><p>${esc(err.message)}</p>
      <div class="actions"><a href="#/">Back to the fleet overview</a></div></div>`;
    return { dispose() {} };
  }
  const damage = /** @type {Damage} */ (rec.damage);
  const summary = /** @type {Summary} */ (rec.summary);
  const boardText = boardLabel({ serial: rec.board_serial, name: rec.board_name });
  const exportPath = api.exportPaths(id);

  el.innerHTML = `<div class="rec-head">
      <div><h1>Recording ${id} <span class="muted">· ${esc(boardText)}</span></h1>
        <div class="facts">
          <span>start <b>${esc(utc(rec.start_utc_ms))}</b></span>
          <span>duration <b>${esc(duration(rec.duration_s))}</b></span>
          <span><b>${esc(rec.n_samples)}</b> samples at <b>${num(rec.rate_hz, 0)} Hz</b></span>
          <span>trigger <b>${esc(rec.trigger)}</b></span>
          ${calibrationFact(rec.calibration_id)}
          ${summary.distance_m != null ? `<span>distance <b>${summary.distance_m >= 1000 ? (summary.distance_m / 1000).toFixed(2) + " km" : summary.distance_m.toFixed(0) + " m"}</b></span>` : ""}
          ${damage.records_dropped ? `<span class="warn">${esc(plural(damage.records_dropped, "record"))} lost in damaged pages</span>` : ""}
        </div>${damageHtml(rec.damage_summary)}</div>
      <span class="spacer"></span>
      ${rec.dump_id != null ? `<a class="trip-link" href="#/dumps/${rec.dump_id}/trip" title="Every segment of this dump on one map, with its legs, stops and events">Trip of dump ${rec.dump_id}</a>` : ""}
      <div class="exports muted">Export:
        <a href="${exportPath.csv}" download>CSV</a> ·
        <a href="${exportPath.gpx}" download>GPX</a> ·
        <a href="${exportPath.geojson}" download>GeoJSON</a>${canShare(rec) ? ` · <button type="button" class="link-button" id="share-button" title="A read-only link to this recording for someone without an account (valid a week)">Share…</button>` : ""}
        <div id="share-out" class="notice" hidden></div></div>
    </div>
    <section class="panel" id="segments"><div class="panel-head"><h2>${rec.dump_id != null ? "Segments on this board's dump" : "This board's recordings"}</h2><span class="muted hint"></span></div>
      <div class="timeline"></div><div class="timeline-axis"><span></span><div class="seg-legend"></div><span></span></div></section>
    <div class="rec-grid">
      <div class="col">
        ${chartPanel(TRACE.id, `${TRACE.figure} · ${TRACE.title}`, "chart-track")}
        <section class="chart-panel viewer-panel" id="view3d"><h3>3D view <span class="readout"></span><span class="event-note" hidden></span></h3>
          <div class="viewer-frame-wrap"></div>
          <div class="colorbar"><span>trajectory colour: speed</span><span class="vmin"></span><span class="ramp"></span><span class="vmax"></span>
            <span class="spacer"></span><span>model axes: <b class="axis-x">X forward</b>, <b class="axis-y">Y left</b>, <b class="axis-z">Z up</b></span></div>
          <div class="replay">
            <button type="button" class="play primary" title="Play or pause the replay (space). Hover a chart to look at a moment, click to move the playhead there, drag across a chart to zoom (double-click zooms out).">▶ Play</button>
            <label class="muted">speed <select class="speed">${SPEEDS.map((s) => `<option value="${s}"${s === 10 ? " selected" : ""}>${s}×</option>`).join("")}</select></label>
            <input type="range" class="scrub" min="0" max="1" step="0.1" value="0" aria-label="replay position">
            <span class="time mono"></span>
            <label class="muted" title="The 3D camera moves with the vehicle"><input type="checkbox" class="follow"> follow</label>
          </div>
          <div class="hint">Hover a chart to look at a moment; click to move the playhead there; drag across a chart to zoom all of them (double-click to zoom out). <span class="kbd">space</span> plays and pauses.</div>
        </section>
      </div>
      <div class="col">${panelsHtml()}<div class="field-charts"></div>
        <section class="chart-panel field-picker" id="field-picker"><label>Add a chart of a stored series
          <select class="pick" aria-label="add a chart of a stored series"><option value="">choose a field…</option>${FIELD_CHARTS.map((p) => `<option value="${esc(p.key)}">${esc(p.title)} (${esc(p.fields.map((n) => field(n).symbol ?? field(n).unit).filter((u, i, a) => u && a.indexOf(u) === i).join(", "))})</option>`).join("")}</select></label>
          <span class="muted hint">every chart shares the cursor and the zoom; the link keeps them</span></section>
      </div>
    </div>
    <div class="rec-review">
      <section class="panel" id="events"><div class="panel-head"><h2>Events</h2><span class="muted hint">shocks, drops and tilts; click one to go there and replay it in 3D</span></div>
        <div class="event-list"><p class="muted">Loading the events…</p></div></section>
      <section class="panel" id="bursts"><div class="panel-head"><h2>Event bursts</h2><span class="muted hint">the accelerometer at the burst rate around each trigger</span></div>
        <ul class="burst-list"><li class="muted">Loading the bursts…</li></ul>
        <div class="burst-view" hidden><div class="burst-head"><h3></h3><span class="spacer"></span>
          <span class="units" role="radiogroup" aria-label="unit"><label><input type="radio" name="burst-unit-${id}" value="g" checked> g</label> <label><input type="radio" name="burst-unit-${id}" value="mps2"> m/s²</label></span>
          <button type="button" class="burst-close" aria-label="close the burst chart">×</button></div>
          <div class="burst-figures muted"></div><div class="readout"></div><div class="burst-host" data-testid="chart-burst"></div></div></section>
    </div>`;
  wireShare(el, id);

  /** @type {import("./contract.js").Series} */
  let body;
  const head = el.querySelector(".rec-head");
  try {
    body = await api.series(id, SHOWN_FIELDS, SERIES_POINTS);
    if (!head.isConnected) return gone;
  } catch (err) {
    if (!head.isConnected) return gone;
    el.querySelector(".rec-grid").innerHTML = `<div class="empty"><h2>The series could not be loaded</h2><p>${esc(err.message)}</p></div>`;
    return { dispose() {} };
  }
  const t = body.t_s;
  if (!t.length) {
    el.querySelector(".rec-grid").innerHTML = `<div class="empty"><h2>No samples in this recording yet</h2>
      <p>${rec.status === "recording" ? "It is being recorded live; samples appear as they arrive." : "The fusion worker has not written its results. Is <code>mrec worker</code> running?"}</p></div>`;
    return { dispose() {} };
  }
  /** @param {string} name */
  const col = (name) => body.series[name] || new Array(t.length).fill(null);
  const east = col(TRACE.x), north = col(TRACE.y);
  const tStart = t[0], tEnd = t[t.length - 1];

  // ---------------- state shared by everything on the page
  const state = {
    t: clamp(Number(params.get("t")), tStart, tEnd, tStart),
    hover: null,
    playing: false,
    speed: 10,
    zoom: null,
    /** @type {{to: number, rest: number} | null} an event's replay: play at 1x until `to`, then rest at `rest` */
    replay: null,
    /** @type {number | null} the selected event's id */
    event: null,
    /** @type {number | null} the open burst's index */
    burst: null,
    /** @type {string | null} the unit of the burst chart */
    burstUnit: "g",
  };
  function clamp(v, lo, hi, dflt) {
    return Number.isFinite(v) ? Math.min(hi, Math.max(lo, v)) : dflt;
  }
  const shownTime = () => (state.hover != null ? state.hover : state.t);

  /** @param {string} sel */
  const tcHost = (sel) => /** @type {HTMLElement} */ (el.querySelector(`${sel} .chart-host`));
  const sizes = () => gridSizes(tcHost(`#${PANELS[0].id}`), tcHost(`#${TRACE.id}`));
  let sz = sizes();
  const gridEl = /** @type {HTMLElement} */ (el.querySelector(".rec-grid"));
  const [leftCol, rightCol] = /** @type {NodeListOf<HTMLElement>} */ (gridEl.querySelectorAll(":scope > .col"));
  /**
   * Fit both columns into the window below the page's head, so all four time charts and the
   * replay controls are on the first screen where the window allows (1920x1080): what the
   * panels need besides their charts (titles, readouts, the 3D view's colour bar and controls)
   * is measured, the rest of the height goes to the charts. A lower window (1280x800) keeps
   * charts of MIN_CHART_PX and scrolls; the replay controls then stay at the window's bottom
   * edge (sticky). One column (under 1100 px wide): the previous sizes.
   */
  function fitToWindow() {
    sz = sizes();
    if (!rightCol || leftCol.offsetTop !== rightCol.offsetTop) return sz; // one column
    const avail = window.innerHeight - (gridEl.getBoundingClientRect().top + window.scrollY) - 10;
    const plots = group.charts.reduce((a, u) => a + u.height, 0);
    const rightOver = rightCol.offsetHeight - plots;
    const leftOver = leftCol.offsetHeight - trace.u.height - viewHost.offsetHeight;
    const plotH = Math.floor(Math.min(240, Math.max(MIN_CHART_PX, (avail - rightOver - LAST_AXIS_PX) / group.charts.length)));
    const leftAvail = Math.max(avail, rightOver + plotH * group.charts.length + LAST_AXIS_PX) - leftOver; // as tall as the right column
    const traceH = Math.round(leftAvail * 0.5);
    return { ...sz, plotH, traceH, viewH: Math.round(leftAvail - traceH) };
  }
  function applySizes() {
    group.charts.forEach((u, i) => u.setSize({ width: sz.rightW, height: sz.plotH + (i === group.charts.length - 1 ? LAST_AXIS_PX : 0) }));
    trace.setSize({ width: sz.leftW, height: sz.traceH });
    viewHost.style.height = `${sz.viewH}px`;
    group.setPlayhead(state.t);
  }

  // ---------------- time charts
  const group = new TimeGroup({
    onHoverTime: (tt) => {
      state.hover = tt;
      showTime();
    },
    onPick: (tt) => setPlayhead(tt, true),
    onZoom: (min, max) => {
      const [a, b] = group.fullRange();
      const full = min <= a + 1e-9 && max >= b - 1e-9;
      state.zoom = full ? null : [min, max];
      trace.setWindow(min, max, full);
      saveUrl();
    },
  });
  const clockUnit = tEnd - tStart >= 3600 ? "h:mm:ss" : "m:ss";
  /** @type {Record<string, any>} uPlot per panel key (speed, roll, heading, alt) */
  const charts = {};
  const panels = panelsFor(rec); // without airspeed where the board has no pitot
  panels.forEach((p, i) => {
    const last = i === panels.length - 1;
    if (p.unmeasured.length) {
      const note = document.createElement("span");
      note.className = "panel-note muted";
      note.dataset.unmeasured = p.unmeasured.join(",");
      note.textContent = `${p.unmeasured.map((n) => field(n).label).join(", ")}: not measured on this board (no pitot)`;
      el.querySelector(`#${p.id} h3`).append(note);
    }
    charts[p.key] = panelChart(tcHost(`#${p.id}`), group, p, [t, ...p.fields.map(col)], {
      legendHost: el.querySelector(`#${p.id} .readout`),
      xLabel: last ? `time since the recording start (${clockUnit})` : `time (${clockUnit})`,
      compactX: !last,
      width: sz.rightW,
      height: sz.plotH,
    });
  });

  // ---------------- Fig 5
  const lat = col("lat_deg"), lon = col("lon_deg");
  const trace = traceChart(tcHost(`#${TRACE.id}`), { t, east, north, lat, lon }, {
    width: sz.leftW,
    height: sz.traceH,
    onHoverTime: (tt) => {
      state.hover = tt;
      if (tt == null) group.parkCursor();
      else for (const u of group.charts) u.setCursor({ left: u.valToPos(tt, "x"), top: 1 }, false);
      showTime();
    },
    onPick: (tt) => setPlayhead(tt, true),
  });

  // ---------------- where the box stood still: one averaged position with its spread
  /**
   * The trip's stops (and the rest of a stationary segment) on this recording's axis, each at
   * the mean of its GPS fixes (GET .../trip: mean_lat_deg, mean_lon_deg, spread_m), placed in
   * the trace's east/north metres through the nearest sample inside it (a local tangent plane:
   * well under a millimetre off for a stop's few metres).
   * @param {import("./contract.js").Trip} trip
   */
  function stopsOnTrace(trip) {
    const seg = trip.segments.find((sg) => sg.recording_id === id);
    if (!seg) return [];
    const toRec = (/** @type {number} */ ts) => ts - seg.start_s + seg.t0_recording_s;
    const out = [];
    for (const st of trip.stops) {
      if (!st.n_fixes || st.mean_lat_deg == null || st.mean_lon_deg == null || st.spread_m == null) continue;
      const from_s = toRec(Math.max(st.start_s, seg.start_s)), to_s = toRec(Math.min(st.end_s, seg.end_s));
      if (to_s < from_s) continue;
      const i0 = nearestIndex(t, from_s), i1 = nearestIndex(t, to_s);
      let ref = -1;
      for (let i = i0; i <= i1 && ref < 0; i++) if ([lat[i], lon[i], east[i], north[i]].every((v) => v != null && Number.isFinite(v))) ref = i;
      if (ref < 0) continue;
      const mPerDeg = (Math.PI / 180) * EARTH_RADIUS_M;
      out.push({
        from_s,
        to_s,
        east: /** @type {number} */ (east[ref]) + (st.mean_lon_deg - /** @type {number} */ (lon[ref])) * mPerDeg * Math.cos((/** @type {number} */ (lat[ref]) * Math.PI) / 180),
        north: /** @type {number} */ (north[ref]) + (st.mean_lat_deg - /** @type {number} */ (lat[ref])) * mPerDeg,
        spread_m: st.spread_m,
        title: `stop ${duration(st.duration_s)}: ${st.n_fixes} fixes within ± ${num(st.spread_m, 1)} m`,
      });
    }
    return out;
  }
  /** @type {ReturnType<typeof stopsOnTrace>} */
  let restStops = [];

  // ---------------- this segment and its gaps on the time axis
  /** @type {{from_s: number, to_s: number, kind: "segment" | "gap"}[]} */
  const bands = [{ from_s: tStart, to_s: tEnd, kind: "segment" }];
  const rate = rec.rate_hz || 1;
  for (const g of damage.gaps || []) {
    const from = rec.start_tick != null ? (g.after_tick - rec.start_tick + 1) / rate : g.at_t_s;
    if (from == null || !Number.isFinite(from)) continue;
    bands.push({ from_s: from, to_s: from + (g.missing_records || 1) / rate, kind: "gap" });
  }
  group.setBands(bands);
  renderSegments(el.querySelector("#segments"), rec, bands)
    .catch(() => {})
    .then(() => fitPasses(2)); // the strip's legend moved the grid down

  // ---------------- 3D view and replay
  const viewHost = el.querySelector(".viewer-frame-wrap");
  viewHost.style.height = `${sz.viewH}px`;
  const viewer = new Viewer3D(viewHost);
  viewer
    .open(id)
    .then((info) => {
      if (!info) return;
      el.querySelector(".colorbar .vmin").textContent = `${num(info.speed_min_mps, 1)} m/s`;
      el.querySelector(".colorbar .vmax").textContent = `${num(info.speed_max_mps, 1)} m/s`;
      // Gaps found in the full-resolution samples, unless the damage report already placed them.
      if (!bands.some((b) => b.kind === "gap") && info.gaps_s && info.gaps_s.length) {
        for (const [from, to] of info.gaps_s) bands.push({ from_s: from, to_s: to, kind: "gap" });
        group.setBands(bands);
        segmentsHint(el.querySelector("#segments"), bands);
      }
      viewer.setTime(shownTime());
      viewer.frame.addEventListener("load", () => {
        try {
          viewer.frame.contentWindow.addEventListener("keydown", onKey);
        } catch (_) {
          /* not same-origin: the page's own keys still work */
        }
      });
    })
    .catch((err) => {
      viewHost.innerHTML = `<div class="viewer-msg">The 3D view could not be opened: ${esc(err.message)}</div>`;
    });

  const playBtn = el.querySelector(".replay .play");
  const speedSel = el.querySelector(".replay .speed");
  const scrub = el.querySelector(".replay .scrub");
  const timeEl = el.querySelector(".replay .time");
  scrub.min = String(tStart);
  scrub.max = String(tEnd);
  scrub.step = String(Math.max((tEnd - tStart) / 2000, 0.05));

  /** The values at time tt, for the readouts. */
  function readoutAt(tt) {
    const i = nearestIndex(t, tt);
    /** @param {string} name */
    const at = (name) => col(name)[i];
    return { i, at, lat: lat[i], lon: lon[i], east: east[i], north: north[i] };
  }

  function utcAt(tt) {
    return rec.start_utc_ms > 0 ? utc(rec.start_utc_ms + (tt - tStart) * 1000) : null;
  }

  function showTime() {
    const tt = shownTime();
    const r = readoutAt(tt);
    trace.setMarker(trace.shownAt(r.i)); // at a stop, its averaged position (the readout keeps the fix)
    const at = utcAt(tt);
    el.querySelector(`#${TRACE.id} .readout`).textContent = `${clock(tt - tStart, true)}${at ? " · " + at : ""} · ${latlon(r.lat, r.lon)} · E ${formatValue("east_m", r.east)}, N ${formatValue("north_m", r.north)}`;
    el.querySelector("#view3d .readout").textContent = ["roll_deg", "pitch_deg", "heading_deg", "speed_mps"]
      .map((name) => `${name.split("_")[0]} ${formatValue(name, r.at(name))}`).join(", ");
    timeEl.textContent = `${clock(state.t - tStart, true)} / ${clock(tEnd - tStart)}`;
    viewer.setTime(tt);
  }

  function setPlayhead(tt, fromUser) {
    state.t = clamp(tt, tStart, tEnd, tStart);
    group.setPlayhead(state.t);
    scrub.value = String(state.t);
    showTime();
    if (fromUser) saveUrl();
  }

  let urlTimer = null;
  function saveUrl() {
    clearTimeout(urlTimer);
    urlTimer = setTimeout(() => {
      const p = new URLSearchParams();
      if (state.t > tStart) p.set("t", state.t.toFixed(1));
      if (state.zoom) {
        p.set("from", state.zoom[0].toFixed(1));
        p.set("to", state.zoom[1].toFixed(1));
      }
      if (state.event != null) p.set("event", String(state.event));
      if (state.burst != null) p.set("burst", String(state.burst));
      if (fieldCharts.size) p.set("charts", [...fieldCharts.keys()].join(","));
      replaceParams(p);
    }, 250);
  }

  let raf = null;
  let last = null;
  function tick(now) {
    if (!state.playing) return;
    if (last != null) {
      const next = state.t + ((now - last) / 1000) * (state.replay ? 1 : state.speed);
      if (state.replay && next >= state.replay.to) {
        const rest = state.replay.rest;
        setPlaying(false);
        setPlayhead(rest, true);
        viewer.focus(rest); // the camera on the box where the replay rests (the impact)
        return;
      }
      if (next >= tEnd) {
        setPlayhead(tEnd);
        setPlaying(false);
        return;
      }
      setPlayhead(next);
      // Keep the playhead in view while zoomed: page the window along.
      if (state.zoom && state.t > state.zoom[1]) {
        const w = state.zoom[1] - state.zoom[0];
        group.setZoom(state.t, Math.min(tEnd, state.t + w));
      }
    }
    last = now;
    raf = requestAnimationFrame(tick);
  }
  /** @param {boolean} on @param {{to: number, rest: number} | null} [replay] an event's replay window */
  function setPlaying(on, replay = null) {
    const wasReplay = state.replay != null;
    state.replay = on ? replay : null;
    // an event's replay: the camera rides with the box; after it, the user's "follow" again
    if (on && replay) viewer.setFollow(true);
    else if (wasReplay) viewer.setFollow(/** @type {HTMLInputElement} */ (el.querySelector(".replay .follow")).checked);
    if (on && !replay && state.t >= tEnd) setPlayhead(tStart);
    state.playing = on;
    playBtn.textContent = on ? "❚❚ Pause" : "▶ Play";
    playBtn.setAttribute("aria-pressed", String(on));
    el.dataset.playing = String(on);
    last = null;
    if (on) raf = requestAnimationFrame(tick);
    else {
      cancelAnimationFrame(raf);
      saveUrl();
    }
  }
  playBtn.addEventListener("click", () => setPlaying(!state.playing));
  speedSel.addEventListener("change", () => {
    state.speed = Number(speedSel.value);
    speedSel.blur();
  });
  scrub.addEventListener("input", () => setPlayhead(Number(scrub.value), true));
  const followBox = el.querySelector(".replay .follow");
  followBox.addEventListener("change", () => {
    viewer.setFollow(followBox.checked);
    followBox.blur();
  });

  function onKey(e) {
    if (e.code !== "Space" && e.key !== " ") return;
    const tag = (e.target && e.target.tagName) || "";
    if (/^(INPUT|TEXTAREA|SELECT|BUTTON)$/.test(tag) && !(tag === "INPUT" && e.target.type === "range")) return;
    e.preventDefault();
    setPlaying(!state.playing);
  }
  document.addEventListener("keydown", onKey);

  // ---------------- charts of any stored series (the field picker)
  /** @type {Map<string, {u: any, section: HTMLElement}>} the picker's charts by key, in the order added */
  const fieldCharts = new Map();
  const fieldHolder = /** @type {HTMLElement} */ (el.querySelector(".field-charts"));
  const picker = /** @type {HTMLSelectElement} */ (el.querySelector("#field-picker .pick"));
  function pickerOptions() {
    for (const opt of picker.options) if (opt.value) opt.disabled = fieldCharts.has(opt.value);
  }
  /** Add the picker's chart `key` (fields.json field_charts), fetched at the page's resolution. @param {string} key */
  async function addFieldChart(key) {
    const p = fieldChart(key);
    if (!p || fieldCharts.has(key)) return;
    fieldHolder.insertAdjacentHTML("beforeend", chartPanel(p.id, p.title, `chart-${p.key}`));
    const section = /** @type {HTMLElement} */ (fieldHolder.lastElementChild);
    section.dataset.fieldChart = key;
    const close = document.createElement("button");
    close.type = "button";
    close.className = "chart-close";
    close.title = `remove the ${p.title} chart`;
    close.textContent = "×";
    close.addEventListener("click", () => removeFieldChart(key));
    section.querySelector("h3").append(close);
    const entry = { u: null, section };
    fieldCharts.set(key, entry);
    pickerOptions();
    saveUrl();
    /** @type {import("./contract.js").Series} */
    let extra;
    try {
      extra = await api.series(id, p.fields, SERIES_POINTS);
    } catch (err) {
      section.querySelector(".chart-host").innerHTML = `<p class="warn">This series could not be loaded: ${esc(err.message)}</p>`;
      return;
    }
    if (fieldCharts.get(key) !== entry) return; // removed while it loaded
    const nulls = extra.t_s.map(() => null);
    entry.u = panelChart(/** @type {HTMLElement} */ (section.querySelector(".chart-host")), group, p, [extra.t_s, ...p.fields.map((n) => extra.series[n] || nulls)], {
      legendHost: section.querySelector(".readout"),
      xLabel: `time (${clockUnit})`,
      compactX: true,
      width: sz.rightW,
      height: sz.plotH,
    });
    if (state.zoom) entry.u.setScale("x", { min: state.zoom[0], max: state.zoom[1] });
    group.setBands(bands);
    group.setMarks(eventMarks(events, state.event));
    fitPasses(2);
  }
  /** @param {string} key */
  function removeFieldChart(key) {
    const entry = fieldCharts.get(key);
    if (!entry) return;
    fieldCharts.delete(key);
    if (entry.u) group.remove(entry.u);
    entry.section.remove();
    pickerOptions();
    saveUrl();
    fitPasses(2);
  }
  picker.addEventListener("change", () => {
    const key = picker.value;
    picker.value = "";
    picker.blur();
    if (key) addFieldChart(key);
  });

  // ---------------- events: flags on the time axis, the list, the replay in 3D
  /** @type {Event[]} */
  let events = [];
  const eventsPanel = /** @type {HTMLElement} */ (el.querySelector("#events"));
  const editable = canReview(rec.fleet_id);
  const eventList = /** @type {HTMLElement} */ (eventsPanel.querySelector(".event-list"));
  /** The flags on the time axis (and on the trace): after a selection or a review. */
  function showMarks() {
    const marks = eventMarks(events, state.event);
    group.setMarks(marks, (mid) => selectEvent(Number(mid)));
    // the same flags on Fig 5, where each event happened (the track's drawn position then)
    const placed = marks
      .map((m) => ({ ...m, ...trace.shownAt(nearestIndex(t, m.t_s)) }))
      .filter((m) => Number.isFinite(m.east) && Number.isFinite(m.north));
    trace.setMarks(placed, (mid) => selectEvent(Number(mid)));
  }
  function showEvents() {
    showMarks();
    eventList.innerHTML = eventListHtml(events, state.event, editable);
    paintSeverities(eventList);
    eventsPanel.dataset.count = String(events.length);
  }
  /** Mark the selected row without drawing the list again (a note being typed stays). */
  function markSelectedRow() {
    eventList.querySelectorAll("tr.event-row").forEach((tr) => tr.classList.toggle("selected", Number(/** @type {HTMLElement} */ (tr).dataset.eventId) === state.event));
  }
  eventsPanel.addEventListener("click", (e) => {
    const go = /** @type {HTMLElement} */ (e.target).closest(".event-go");
    if (go) selectEvent(Number(/** @type {HTMLElement} */ (go).dataset.eventId));
  });
  wireReview(eventList, {
    rowSelector: "tr.event-row",
    idOf: (tr) => Number(tr.dataset.eventId),
    onSaved: (saved) => {
      const i = events.findIndex((x) => x.id === saved.id);
      if (i >= 0) events[i] = { ...events[i], review: saved.review };
      eventList.querySelector(`tr.event-row[data-event-id="${saved.id}"]`)?.classList.toggle("reviewed", saved.review.reviewed);
      showMarks();
    },
  });
  /**
   * Go to an event: the playhead to it, the charts zoomed around it, its struck face shown on
   * the model, and the 3D view replaying the box's pose from before it to after it at 1x,
   * coming to rest on the impact (a drop's, a shock's peak, a tilt's maximum).
   * @param {number} eventId
   */
  function selectEvent(eventId) {
    const ev = events.find((x) => x.id === eventId);
    const span = ev && eventSpan(ev);
    if (!ev || !span) return;
    state.event = ev.id;
    showMarks();
    markSelectedRow();
    const a = Math.max(tStart, span.start - ZOOM_MARGIN_S), b = Math.min(tEnd, span.end + ZOOM_MARGIN_S);
    if (b > a) group.setZoom(a, b);
    viewer.highlight(ev.struck_face || null);
    const note = el.querySelector("#view3d .event-note");
    note.hidden = false;
    note.textContent = `replaying ${eventTitle(ev)}${ev.struck_face ? " · struck face in red" : ""}`;
    const from = Math.max(tStart, span.start - REPLAY_BEFORE_S);
    const to = Math.min(tEnd, span.end + REPLAY_AFTER_S);
    setPlaying(false);
    setPlayhead(from);
    viewer.focus(from); // the camera to the box, then with it through the replay
    setPlaying(true, { to, rest: span.key });
    const burst = bursts.find((x) => Math.abs(burstTime(x) - span.key) <= 1.0);
    if (burst && burst.burst_index !== state.burst) openBurst(burst.burst_index);
    saveUrl();
    gridEl.scrollIntoView({ block: "nearest" });
  }

  // ---------------- event bursts: the list and a burst's waveform chart
  /** @type {BurstInfo[]} */
  let bursts = [];
  const burstsPanel = /** @type {HTMLElement} */ (el.querySelector("#bursts"));
  const burstViewEl = /** @type {HTMLElement} */ (burstsPanel.querySelector(".burst-view"));
  /** @type {ReturnType<typeof burstChart> | null} */
  let burstView = null;
  /** The trigger's time on this recording's axis, s. @param {BurstInfo} b */
  const burstTime = (b) => (rec.start_tick != null ? (b.trigger_tick - rec.start_tick) / rate + b.trigger_offset_ms / 1000 : NaN);
  function showBursts() {
    const list = burstsPanel.querySelector(".burst-list");
    burstsPanel.dataset.count = String(bursts.length);
    list.innerHTML = bursts.length
      ? bursts.map((b) => burstRow(b, burstTime(b), b.burst_index === state.burst)).join("")
      : `<li class="muted">${rec.dump_id == null ? "A live recording has no event bursts." : "No event bursts in this segment (the board records them from flash format 2 on, when |a| leaves its band around 1 g)."}</li>`;
  }
  burstsPanel.querySelector(".burst-list").addEventListener("click", (e) => {
    const btn = /** @type {HTMLElement} */ (e.target).closest(".burst-open");
    if (!btn) return;
    const b = Number(/** @type {HTMLElement} */ (btn).dataset.burst);
    openBurst(b);
    const bt = burstTime(bursts.find((x) => x.burst_index === b));
    if (Number.isFinite(bt)) setPlayhead(bt, true);
  });
  /** Open burst `burstIndex` of this segment as its waveform chart. @param {number} burstIndex */
  async function openBurst(burstIndex) {
    const info = bursts.find((b) => b.burst_index === burstIndex);
    if (!info || rec.dump_id == null) return;
    state.burst = burstIndex;
    showBursts();
    saveUrl();
    burstViewEl.hidden = false;
    burstViewEl.dataset.burst = String(burstIndex);
    burstViewEl.dataset.state = "loading";
    burstViewEl.querySelector("h3").textContent = `Burst ${burstIndex}: ${burstReason(info)} at ${num(burstTime(info), 2)} s`;
    burstViewEl.querySelector(".burst-figures").textContent = burstFigures(info);
    let samples;
    try {
      samples = await api.burst(rec.dump_id, info.segment_index, info.burst_index, info.board_serial);
    } catch (err) {
      burstViewEl.dataset.state = "failed";
      burstViewEl.querySelector(".burst-host").innerHTML = `<p class="warn">The burst could not be loaded: ${esc(err.message)}</p>`;
      return;
    }
    if (state.burst !== burstIndex) return; // another was opened meanwhile
    burstView?.destroy();
    const host = /** @type {HTMLElement} */ (burstViewEl.querySelector(".burst-host"));
    host.replaceChildren();
    const legend = burstViewEl.querySelector(".readout");
    legend.replaceChildren();
    burstView = burstChart(host, samples, { unit: state.burstUnit, width: Math.max(320, host.clientWidth || burstsPanel.clientWidth - 30), height: BURST_CHART_PX, legendHost: legend });
    burstViewEl.dataset.state = "shown";
    window.mrec.recording.burstChart = burstView;
  }
  burstViewEl.querySelector(".units").addEventListener("change", (e) => {
    state.burstUnit = /** @type {HTMLInputElement} */ (e.target).value;
    burstView?.setUnit(state.burstUnit);
  });
  burstViewEl.querySelector(".burst-close").addEventListener("click", () => {
    burstView?.destroy();
    burstView = null;
    state.burst = null;
    burstViewEl.hidden = true;
    showBursts();
    saveUrl();
  });

  // ---------------- initial zoom and playhead from the URL
  const from = Number(params.get("from")), to = Number(params.get("to"));
  if (Number.isFinite(from) && Number.isFinite(to) && to > from) group.setZoom(from, to);
  setPlayhead(state.t);
  // uPlot commits its first layout asynchronously; then fit, and fit once more (a readout that
  // wraps at the new width changes what the panels need besides their plots)
  let left = false; // the page was left: its grid is gone, a late answer (the segments' strip) fits nothing
  const fitPasses = (/** @type {number} */ n) => {
    if (left) return;
    sz = fitToWindow();
    applySizes();
    if (n > 1) requestAnimationFrame(() => fitPasses(n - 1));
  };
  requestAnimationFrame(() => {
    setPlayhead(state.t);
    fitPasses(2);
  });
  for (const key of (params.get("charts") || "").split(",")) if (key) addFieldChart(key);
  const wantedEvent = Number(params.get("event"));
  const wantedBurst = Number(params.get("burst"));
  const tripP = api.recordingTrip(id).catch(() => null); // no trip yet (live, still fused): the raw trace
  api
    .recordingBursts(id)
    .then((list) => {
      bursts = list;
      showBursts();
      if (params.has("burst") && Number.isFinite(wantedBurst)) openBurst(wantedBurst);
    })
    .catch((err) => {
      burstsPanel.querySelector(".burst-list").innerHTML = `<li class="warn">The bursts could not be loaded: ${esc(err.message)}</li>`;
    })
    .then(() => tripP)
    .then((trip) => {
      restStops = trip ? stopsOnTrace(trip) : [];
      trace.setStops(restStops);
      el.querySelector(`#${TRACE.id}`).dataset.stops = String(restStops.length);
      showTime();
    })
    .then(() => api.recordingEvents(id))
    .then((list) => {
      events = list;
      showEvents();
      if (params.has("event") && Number.isFinite(wantedEvent)) selectEvent(wantedEvent);
    })
    .catch((err) => {
      eventsPanel.querySelector(".event-list").innerHTML = `<p class="warn">The events could not be loaded: ${esc(err.message)}</p>`;
    });

  // ---------------- resize
  let resizeTimer = null;
  function onResize() {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(() => {
      fitPasses(2);
      const host = burstViewEl.querySelector(".burst-host");
      if (burstView && host.clientWidth) burstView.setSize({ width: host.clientWidth, height: BURST_CHART_PX });
    }, 120);
  }
  window.addEventListener("resize", onResize);
  // Closing the tab: free the page's viser server now rather than after the idle timeout.
  const onPageHide = () => viewer.dispose();
  window.addEventListener("pagehide", onPageHide);

  // For the browser tests and for people poking at the page from the console.
  window.mrec = Object.assign(window.mrec || {}, {
    recording: { id, charts, fieldCharts, trace, group, viewer, state, setPlayhead, setPlaying, selectEvent, openBurst, addFieldChart, points: t.length, events: () => events, bursts: () => bursts, stops: () => restStops },
  });

  return {
    dispose() {
      left = true;
      setPlaying(false);
      document.removeEventListener("keydown", onKey);
      window.removeEventListener("resize", onResize);
      window.removeEventListener("pagehide", onPageHide);
      viewer.dispose();
      group.destroy();
      trace.destroy();
      burstView?.destroy();
      if (window.mrec) delete window.mrec.recording;
    },
    /** Only the query changed (a link from the trip page to an event or a time of this recording). @param {URLSearchParams} next */
    update(next) {
      const ev = events.find((e) => String(e.id) === next.get("event"));
      if (ev) selectEvent(ev.id);
      else if (next.has("t")) setPlayhead(Number(next.get("t")), true);
      const b = Number(next.get("burst"));
      if (next.has("burst") && Number.isFinite(b) && b !== state.burst) openBurst(b);
    },
  };
}

/** The strip of the dump's segments (the board's triggered recordings) on a UTC axis; for a
 * live recording (no dump), the board's recordings. Each segment is coloured and lettered by its
 * trigger (legend under the strip), at least SEG_MIN_PX wide, its tooltip saying which it is. */
async function renderSegments(panel, rec, bands) {
  const strip = panel.querySelector(".timeline");
  const [axisL, axisR] = panel.querySelectorAll(".timeline-axis > span");
  /** @type {Recording[]} */
  let siblings = [];
  try {
    siblings = await api.recordings(rec.dump_id != null ? { dump: rec.dump_id, limit: 500, order: /** @type {"oldest"} */ ("oldest") } : { board: rec.board_serial, limit: 500, order: /** @type {"oldest"} */ ("oldest") });
  } catch (_) {
    siblings = []; // the strip is a convenience: the page works without it
  }
  if (!siblings.some((r) => r.id === rec.id)) siblings.push(rec);
  const timed = siblings.filter((r) => r.start_utc_ms > 0);
  panel.dataset.segments = String(siblings.length);
  panel.dataset.source = rec.dump_id != null ? "dump" : "board";
  segmentsHint(panel, bands);
  const widthPx = strip.clientWidth || 800;
  /** @type {{r: Recording, x: number, w: number}[]} in px, in time order */
  let boxes;
  if (timed.length !== siblings.length || !timed.length) {
    // No board clock: lay segments out in order, equal widths.
    siblings.sort((a, b) => a.segment_index - b.segment_index || a.id - b.id);
    const w = widthPx / siblings.length;
    boxes = siblings.map((r, i) => ({ r, x: i * w, w: Math.max(w - 3, 1) }));
    axisL.textContent = "board clock not set: segments in recorded order";
    axisR.textContent = "";
  } else {
    const endOf = (r) => r.end_utc_ms ?? r.start_utc_ms + r.duration_s * 1000;
    timed.sort((a, b) => a.start_utc_ms - b.start_utc_ms || a.id - b.id);
    const t0 = timed[0].start_utc_ms;
    const t1 = Math.max(...timed.map(endOf));
    const span = Math.max(t1 - t0, 1);
    boxes = timed.map((r) => ({ r, x: ((r.start_utc_ms - t0) / span) * widthPx, w: ((endOf(r) - r.start_utc_ms) / span) * widthPx }));
    axisL.textContent = utc(t0);
    axisR.textContent = utc(t1);
  }
  // A short segment gets room for its letter: widen it and push the next ones right, then
  // pull back from the end so the last one stays inside the strip.
  let end = 0;
  for (const b of boxes) {
    b.w = Math.max(b.w, SEG_MIN_PX);
    b.x = Math.max(b.x, end);
    end = b.x + b.w + 1;
  }
  let limit = widthPx;
  for (let i = boxes.length - 1; i >= 0; i--) {
    const b = boxes[i];
    if (b.x + b.w > limit) b.x = Math.max(0, limit - b.w);
    limit = b.x - 1;
  }
  strip.innerHTML = boxes.map((b) => segLink(b.r, rec, b.w)).join("");
  // placed through the CSSOM: the page's Content-Security-Policy refuses style attributes in markup
  strip.querySelectorAll("a.seg").forEach((a, i) => {
    const b = boxes[i];
    a.style.left = `${(b.x / widthPx) * 100}%`;
    a.style.width = `${(b.w / widthPx) * 100}%`;
    a.style.setProperty("--seg", triggerStyle(b.r.trigger).color);
  });
  const shown = [...new Set(boxes.map((b) => b.r.trigger))];
  panel.querySelector(".seg-legend").innerHTML = `<span class="muted">trigger:</span> ` + shown
    .map((name) => {
      const st = triggerStyle(name);
      return `<span class="seg-key" data-trigger="${esc(name)}"><i>${esc(st.letter)}</i> ${esc(st.text)}</span>`;
    })
    .join("");
  panel.querySelectorAll(".seg-legend .seg-key").forEach((key) => {
    /** @type {HTMLElement} */ (key.querySelector("i")).style.background = triggerStyle(key.getAttribute("data-trigger") || "").color;
  });
}

function segmentsHint(panel, bands) {
  const n = Number(panel.dataset.segments || 0);
  const gaps = bands.filter((b) => b.kind === "gap").length;
  const what = panel.dataset.source === "board" ? `${plural(n, "recording")} of this board` : `${plural(n, "segment")} in this dump`;
  panel.querySelector(".hint").textContent = [
    n ? what : "",
    gaps ? `${plural(gaps, "gap")} (records lost) inside this one, red on the time axis` : "",
    "this recording is shaded blue on every chart",
  ].filter(Boolean).join(" · ");
}

/** @param {Recording} r @param {Recording} rec @param {number} widthPx */
function segLink(r, rec, widthPx) {
  const st = triggerStyle(r.trigger);
  // the letter always (the legend names it); the duration too where it fits (~7 px a character)
  const label = `${st.letter} · ${duration(r.duration_s)}`;
  const text = widthPx >= label.length * 7 + 12 ? label : st.letter;
  const when = r.start_utc_ms > 0 ? `, from ${utc(r.start_utc_ms)}` : "";
  return `<a class="seg${r.id === rec.id ? " current" : ""}" data-trigger="${esc(r.trigger)}" data-recording="${r.id}" href="#/recordings/${r.id}" title="Recording ${r.id}: ${esc(st.text)} (${esc(r.trigger)}), ${esc(duration(r.duration_s))}${esc(when)}">${esc(text)}</a>`;
}
