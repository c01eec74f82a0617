// Charts on uPlot for the recording page and the live page alike: time charts that share one
// cursor and one zoom, a playhead, shaded segments and gaps on the time axis, and the GPS trace in
// local east/north metres. What a chart shows (labels, units, colours, axis rules, heading as
// dots) comes from the fields table (fields.json), so both pages draw a field the same way.

import uPlot from "../vendor/uplot/uPlot.esm.js";
import { clock, num, esc } from "./format.js";
import { field, PANELS, panelTitle } from "./fields.js";

const AXIS_FONT = '12px system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif';
const LABEL_FONT = '600 12px system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif';

const TRACK_COLOR = field("east_m").color;

function axis(label, extra = {}) {
  return {
    label,
    font: AXIS_FONT,
    labelFont: LABEL_FONT,
    stroke: "#4a5366",
    grid: { stroke: "#e6e9ef", width: 1 },
    ticks: { stroke: "#cfd5de", width: 1, size: 5 },
    ...extra,
  };
}

/** Steps for the time axis, in seconds: round seconds, minutes and hours (uPlot's own steps
 * for a plain number axis are 1-2-5 decades, which put ticks on 8:20, 16:40, 25:00). */
export const TIME_STEPS_S = [
  0.1, 0.2, 0.5, 1, 2, 5, 10, 15, 30,
  60, 120, 300, 600, 900, 1800,
  3600, 7200, 10800, 21600, 43200, 86400,
];

/** Tick labels for seconds since the start: 0:30, 1:00 ... or 1:02:00 past an hour; tenths
 * when the step is under a second. */
function timeTicks(_u, vals, _axis, _space, step) {
  return vals.map((v) => (v == null ? "" : clock(v, step < 1)));
}

const MARK_PX = 17; // an event flag's width and a little: closer flags go into the next lane down
const MAX_MARK_LANES = 3;

/** Time charts that move together: one hover cursor, one zoom, one playhead. */
export class TimeGroup {
  /** @param {{onHoverTime?: (t: number | null) => void, onPick?: (t: number) => void, onZoom?: (min: number, max: number) => void}} [listeners] */
  constructor({ onHoverTime, onPick, onZoom } = {}) {
    this.key = `mrec-${Math.random().toString(36).slice(2)}`;
    this.sync = uPlot.sync(this.key);
    this.charts = [];
    this.listeners = { hover: onHoverTime, pick: onPick, zoom: onZoom };
    this.playhead = null;
    this.hovered = null; // the chart under the mouse, if any
    this.zooming = false;
    this.bands = []; // [{from_s, to_s, kind: "segment"|"gap", label}]
    /** @type {{id: number | string, t_s: number, letter: string, color: string, ink?: string, title: string, selected?: boolean, reviewed?: boolean}[]} */
    this.marks = []; // events on the time axis (setMarks)
    /** @type {((id: number | string) => void) | null} */
    this.onMark = null;
  }

  add(u) {
    this.charts.push(u);
    const over = u.over;
    over.addEventListener("mouseenter", () => (this.hovered = u));
    over.addEventListener("mouseleave", () => {
      if (this.hovered === u) this.hovered = null;
      if (this.listeners.hover) this.listeners.hover(null);
      // uPlot hides the cursor on leave; park it back on the playhead.
      setTimeout(() => this.parkCursor(), 0);
    });
    let downX = null;
    over.addEventListener("mousedown", (e) => (downX = e.clientX));
    over.addEventListener("mouseup", (e) => {
      // A click (not a drag-to-zoom) puts the playhead there.
      if (downX != null && Math.abs(e.clientX - downX) < 3 && this.listeners.pick) {
        const rect = over.getBoundingClientRect();
        const t = u.posToVal(e.clientX - rect.left, "x");
        if (Number.isFinite(t)) this.listeners.pick(t);
      }
      downX = null;
    });
    const line = document.createElement("div");
    line.className = "playhead";
    line.style.cssText = "position:absolute;top:0;bottom:0;width:0;border-left:2px solid var(--playhead);pointer-events:none;display:none";
    over.append(line);
    u._playheadEl = line;
    const marks = document.createElement("div");
    marks.className = "event-marks";
    // A mark's flag is clicked, not dragged: keep its presses from starting uPlot's zoom drag
    // and from the chart's own click (which moves the playhead).
    for (const type of ["mousedown", "mouseup"]) {
      marks.addEventListener(type, (e) => {
        if (/** @type {HTMLElement} */ (e.target).closest(".flag")) e.stopPropagation();
      });
    }
    marks.addEventListener("click", (e) => {
      const mark = /** @type {HTMLElement} */ (e.target).closest(".event-mark");
      if (mark && this.onMark) this.onMark(/** @type {HTMLElement} */ (mark).dataset.id);
    });
    over.append(marks);
    u._marksEl = marks;
    this.placePlayhead(u);
  }

  /** Take a chart out of the group (a field chart the user removed) and free it. */
  remove(u) {
    this.charts = this.charts.filter((c) => c !== u);
    if (this.hovered === u) this.hovered = null;
    this.sync.unsub(u);
    u.destroy();
  }

  /**
   * Events on every chart's time axis: a flag (letter by kind, colour by severity; hollow with a
   * check once reviewed) over a dashed line, its label on hover; a click on a flag calls `onMark(id)` (the id as a string).
   * @param {TimeGroup["marks"]} marks @param {(id: string) => void} [onMark]
   */
  setMarks(marks, onMark) {
    this.marks = marks || [];
    if (onMark) this.onMark = onMark;
    for (const u of this.charts) this.placeMarks(u, true);
  }

  placeMarks(u, rebuild = false) {
    const host = u._marksEl;
    if (!host) return;
    if (rebuild || host.childElementCount !== this.marks.length) {
      host.innerHTML = this.marks
        .map((m) => `<div class="event-mark${m.selected ? " selected" : ""}${m.reviewed ? " reviewed" : ""}" data-id="${esc(String(m.id))}">`
          + `<span class="flag" role="button" tabindex="-1" aria-label="${esc(m.title)}">${esc(m.letter)}</span><span class="tip">${esc(m.title)}</span></div>`)
        .join("");
      // colours through the CSSOM: the page's Content-Security-Policy refuses style attributes in markup
      this.marks.forEach((m, i) => {
        const el = /** @type {HTMLElement} */ (host.children[i]);
        el.style.setProperty("--sev", m.color);
        el.style.setProperty("--sev-ink", m.ink || "#fff");
      });
    }
    const { min, max } = u.scales.x;
    const laneEnds = []; // the x of the last flag in each lane: flags closer than MARK_PX stack down
    const order = this.marks.map((m, i) => i).sort((a, b) => this.marks[a].t_s - this.marks[b].t_s);
    for (const i of order) {
      const el = /** @type {HTMLElement} */ (host.children[i]);
      const t = this.marks[i].t_s;
      const inside = t >= min && t <= max;
      el.style.display = inside ? "block" : "none";
      if (!inside) continue;
      const x = u.valToPos(t, "x");
      let lane = laneEnds.findIndex((end) => x - end >= MARK_PX);
      if (lane < 0) lane = laneEnds.length < MAX_MARK_LANES ? laneEnds.length : MAX_MARK_LANES - 1;
      laneEnds[lane] = x;
      el.style.left = `${x}px`;
      el.style.setProperty("--lane", String(lane));
    }
  }

  /** Hook for a chart's setCursor: report the hovered time (only from the chart under the mouse). */
  cursorMoved(u) {
    if (this.hovered !== u || !this.listeners.hover) return;
    const left = u.cursor.left;
    if (left == null || left < 0) return;
    const t = u.posToVal(left, "x");
    if (Number.isFinite(t)) this.listeners.hover(t);
  }

  /** Hook for a chart's setScale: apply the same x range to every other chart. */
  scaleChanged(u, key) {
    if (key !== "x" || this.zooming) return;
    const { min, max } = u.scales.x;
    this.zooming = true;
    try {
      for (const other of this.charts) {
        if (other !== u && (other.scales.x.min !== min || other.scales.x.max !== max)) other.setScale("x", { min, max });
      }
    } finally {
      this.zooming = false;
    }
    for (const c of this.charts) this.placePlayhead(c);
    if (this.listeners.zoom) this.listeners.zoom(min, max);
  }

  setZoom(min, max) {
    if (!this.charts.length) return;
    this.charts[0].setScale("x", { min, max });
  }

  resetZoom() {
    const [min, max] = this.fullRange();
    this.setZoom(min, max);
  }

  fullRange() {
    const xs = this.charts.flatMap((u) => (u.data[0] && u.data[0].length ? [u.data[0][0], u.data[0][u.data[0].length - 1]] : []));
    return xs.length ? [Math.min(...xs), Math.max(...xs)] : [0, 1];
  }

  setPlayhead(t) {
    this.playhead = t;
    for (const u of this.charts) this.placePlayhead(u);
    if (!this.hovered) this.parkCursor();
  }

  placePlayhead(u) {
    this.placeMarks(u);
    const el = u._playheadEl;
    if (!el) return;
    const t = this.playhead;
    if (t == null || t < u.scales.x.min || t > u.scales.x.max) {
      el.style.display = "none";
      return;
    }
    el.style.display = "block";
    el.style.left = `${u.valToPos(t, "x") - 1}px`;
  }

  /** Show every chart's cursor (and its readout) at the playhead when nobody hovers. */
  parkCursor() {
    if (this.hovered || this.playhead == null) return;
    for (const u of this.charts) {
      const width = u.over.clientWidth;
      let left = u.valToPos(this.playhead, "x");
      if (left > width && left < width + 1) left = width; // the newest sample, at the right edge
      if (Number.isFinite(left) && left >= 0 && left <= width) u.setCursor({ left, top: 1 }, false);
    }
  }

  setBands(bands) {
    this.bands = bands || [];
    for (const u of this.charts) u.redraw(false, false);
  }

  drawBands(u) {
    if (!this.bands.length) return;
    const ctx = u.ctx;
    const { top, height } = u.bbox;
    ctx.save();
    for (const b of this.bands) {
      const x0 = u.valToPos(b.from_s, "x", true);
      const x1 = u.valToPos(b.to_s, "x", true);
      const left = Math.max(u.bbox.left, Math.min(x0, x1));
      const right = Math.min(u.bbox.left + u.bbox.width, Math.max(x0, x1));
      if (right <= left && b.kind !== "gap") continue;
      ctx.fillStyle = b.kind === "gap" ? "rgba(198, 40, 40, 0.16)" : "rgba(47, 111, 222, 0.07)";
      ctx.fillRect(left, top, Math.max(right - left, 2 * uPlot.pxRatio), height);
      if (b.kind === "segment") {
        ctx.strokeStyle = "rgba(47, 111, 222, 0.55)";
        ctx.lineWidth = uPlot.pxRatio;
        ctx.setLineDash([4 * uPlot.pxRatio, 3 * uPlot.pxRatio]);
        for (const x of [x0, x1]) {
          if (x >= u.bbox.left && x <= u.bbox.left + u.bbox.width) {
            ctx.beginPath();
            ctx.moveTo(x, top);
            ctx.lineTo(x, top + height);
            ctx.stroke();
          }
        }
      }
    }
    ctx.restore();
  }

  destroy() {
    for (const u of this.charts) u.destroy();
    this.charts = [];
  }
}

/** y range that never collapses to a line: at least `minSpan` tall around the data. */
function spanRange(minSpan) {
  return (_u, min, max) => {
    if (min == null || max == null) return [0, minSpan];
    if (max - min < minSpan) {
      const mid = (min + max) / 2;
      return [mid - minSpan / 2, mid + minSpan / 2];
    }
    const pad = (max - min) * 0.05;
    return [min - pad, max + pad];
  };
}

/**
 * One time chart. `series`: [{label, unit, color, digits, dots}], `data`: [t_s[], ...values[]].
 * Returns the uPlot instance (its .data holds what is drawn).
 */
export function timeChart(host, group, { yLabel, xLabel, compactX, series, data, width, height, yRange, yTicks, legendHost, minSpan, zoom = true }) {
  const opts = {
    width,
    height,
    pxAlign: false,
    scales: { x: { time: false }, y: yRange ? { range: yRange } : { auto: true, range: spanRange(minSpan ?? 1) } },
    cursor: {
      sync: { key: group.key, setSeries: false, scales: ["x", null] },
      y: false,
      drag: { x: zoom, y: false, setScale: zoom },
      points: { size: 7 },
    },
    legend: { live: true, ...(legendHost ? { mount: (_u, el) => legendHost.append(el) } : {}) },
    axes: [
      axis(xLabel ?? "time (m:ss)", { values: timeTicks, incrs: TIME_STEPS_S, ...(compactX ? { labelSize: 16, size: 30, labelFont: AXIS_FONT } : {}) }),
      axis(yLabel, { size: 58, space: 22, ...(yTicks ? { splits: yTicks } : {}) }),
    ],
    series: [
      { label: "t", value: (_u, v) => (v == null ? "–" : clock(v, true)) },
      ...series.map((s) => ({
        label: s.label,
        stroke: s.color,
        width: 1.6,
        spanGaps: false,
        // `dots`: a circular quantity (heading) drawn as points, never as a line across the
        // 360/0 wrap (uPlot drops gaps narrower than a pixel, so a null alone is not enough)
        ...(s.dots ? { paths: () => null, points: { show: true, size: 2.5, width: 0, fill: s.color } } : { points: { show: false } }),
        value: (_u, v) => (v == null || !Number.isFinite(v) ? "–" : `${num(v, s.digits ?? 1)} ${s.unit}`),
      })),
    ],
    hooks: {
      setCursor: [(u) => group.cursorMoved(u)],
      setScale: [(u, key) => group.scaleChanged(u, key)],
      drawClear: [(u) => group.drawBands(u)],
    },
  };
  const u = new uPlot(/** @type {any} */ (opts), data, host);
  group.sync.sub(u);
  group.add(u);
  return u;
}

/**
 * One panel of the fields table (fields.json `panels`) as a time chart: its fields' labels,
 * units and colours, its y axis rule (fixed range and ticks, or a minimum span), heading as dots.
 * `data`: [t_s[], one array per panel field]; `opts`: timeChart's sizes, legend host, x label.
 * @param {HTMLElement} host
 * @param {TimeGroup} group
 * @param {import("./fields.js").Panel} panel
 * @param {(number | null)[][]} data
 * @param {object} opts
 */
export function panelChart(host, group, panel, data, opts) {
  const y = panel.y || {};
  return timeChart(host, group, {
    yLabel: panel.axis,
    series: panel.fields.map((name) => {
      const f = field(name);
      return { label: f.label, unit: f.symbol ?? f.unit, color: f.color, digits: f.digits, dots: f.draw === "dots" };
    }),
    data,
    ...(y.fixed ? { yRange: y.fixed, yTicks: () => y.ticks || y.fixed } : { minSpan: y.min_span ?? 1 }),
    ...opts,
  });
}

/**
 * Chart sizes for the two-column grid (recording and live pages): fit 1280x800 and 1920x1080
 * without tiny plots. `rightHost`/`leftHost`: a time chart's and the trace's host elements.
 * @param {HTMLElement} rightHost
 * @param {HTMLElement} leftHost
 */
export function gridSizes(rightHost, leftHost) {
  const rightW = rightHost.clientWidth || 600;
  const leftW = leftHost.clientWidth || 600;
  const plotH = Math.round(Math.max(150, Math.min(240, (window.innerHeight - 120) / 4 - 56)));
  return { rightW, leftW, plotH, traceH: Math.round(plotH * 2 + 30), viewH: Math.round(Math.max(280, plotH * 2 - 20)) };
}

/**
 * Fig 5: the GPS track in local east/north metres, equal scale on both axes, start and end
 * marked, arrows along it for the direction of travel, and a marker at the cursor time.
 * `track`: {t, east, north, lat, lon}. `onHoverTime(t|null)` when the mouse is near the track.
 * `setStops`: where the box stood still the track is the stop's one averaged position with a
 * circle of its spread, not the GPS noise of the fixes there. `setMarks`: the events where they
 * happened (a flag each, as on the time charts; a click calls `onMark(id)`).
 */
/**
 * @param {HTMLElement} host
 * @param {{t: number[], east: (number | null)[], north: (number | null)[], lat: (number | null)[], lon: (number | null)[]}} track
 * @param {{width: number, height: number, onHoverTime?: (t: number | null) => void, onPick?: (t: number) => void}} opts
 */
export function traceChart(host, track, { width, height, onHoverTime, onPick }) {
  const state = { marker: null, window: null, hoverIdx: null };
  let n = track.t.length;
  /** @type {{from_s: number, to_s: number, east: number, north: number, spread_m: number, title: string}[]} */
  let stops = [];
  /** The samples as drawn: inside a stop, the stop's averaged position. */
  let shown = { east: track.east, north: track.north };
  /** @type {{id: number | string, east: number, north: number, letter: string, color: string, ink?: string, title: string, selected?: boolean, reviewed?: boolean}[]} */
  let marks = [];
  /** @type {((id: string) => void) | null} */
  let onMark = null;

  function atRest() {
    if (!stops.length) return { east: track.east, north: track.north };
    const east = track.east.slice(), north = track.north.slice();
    for (const st of stops) {
      for (let i = 0; i < n; i++) {
        if (track.t[i] >= st.from_s && track.t[i] <= st.to_s && Number.isFinite(east[i]) && Number.isFinite(north[i])) {
          east[i] = st.east;
          north[i] = st.north;
        }
      }
    }
    return { east, north };
  }

  function fitRange(i0, i1) {
    let xmin = Infinity, xmax = -Infinity, ymin = Infinity, ymax = -Infinity;
    for (let i = i0; i <= i1; i++) {
      const x = shown.east[i], y = shown.north[i];
      if (x == null || y == null || !Number.isFinite(x) || !Number.isFinite(y)) continue;
      if (x < xmin) xmin = x;
      if (x > xmax) xmax = x;
      if (y < ymin) ymin = y;
      if (y > ymax) ymax = y;
    }
    if (!Number.isFinite(xmin)) return { x: [-50, 50], y: [-50, 50] };
    return { x: [xmin, xmax], y: [ymin, ymax] };
  }

  /** Equal metres per pixel on both axes, padded a little. */
  function aspectRange(u, box) {
    const plotW = Math.max(u.bbox.width / uPlot.pxRatio, 50);
    const plotH = Math.max(u.bbox.height / uPlot.pxRatio, 50);
    let [x0, x1] = box.x;
    let [y0, y1] = box.y;
    let w = Math.max(x1 - x0, 10), h = Math.max(y1 - y0, 10);
    w *= 1.15;
    h *= 1.15;
    const perPx = Math.max(w / plotW, h / plotH);
    const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
    return { x: [cx - (perPx * plotW) / 2, cx + (perPx * plotW) / 2], y: [cy - (perPx * plotH) / 2, cy + (perPx * plotH) / 2] };
  }

  function trackPath(u, seriesIdx) {
    const s = u.series[seriesIdx];
    const p = new Path2D();
    let pen = false;
    for (let i = 0; i < n; i++) {
      const x = shown.east[i], y = shown.north[i];
      if (x == null || y == null || !Number.isFinite(x) || !Number.isFinite(y)) {
        pen = false;
        continue;
      }
      const px = u.valToPos(x, "x", true), py = u.valToPos(y, "y", true);
      if (pen) p.lineTo(px, py);
      else p.moveTo(px, py);
      pen = true;
    }
    return { stroke: p, fill: null, clip: null, flags: 0, _s: s };
  }

  function drawOverlay(u) {
    const ctx = u.ctx;
    const r = uPlot.pxRatio;
    const X = (i) => u.valToPos(shown.east[i], "x", true);
    const Y = (i) => u.valToPos(shown.north[i], "y", true);
    const ok = (i) => Number.isFinite(shown.east[i]) && Number.isFinite(shown.north[i]);
    ctx.save();
    ctx.beginPath();
    ctx.rect(u.bbox.left, u.bbox.top, u.bbox.width, u.bbox.height);
    ctx.clip();
    // Zoomed time window: draw that stretch bold over the faint full track.
    if (state.window) {
      const [a, b] = state.window;
      ctx.strokeStyle = TRACK_COLOR;
      ctx.lineWidth = 3.2 * r;
      ctx.beginPath();
      let pen = false;
      for (let i = 0; i < n; i++) {
        if (track.t[i] < a || track.t[i] > b || !ok(i)) {
          pen = false;
          continue;
        }
        if (pen) ctx.lineTo(X(i), Y(i));
        else ctx.moveTo(X(i), Y(i));
        pen = true;
      }
      ctx.stroke();
    }
    // Direction of travel: arrowheads spaced along the drawn length.
    const spacing = 150 * r;
    let acc = spacing / 2;
    ctx.fillStyle = "#1d4fa8";
    for (let i = 1; i < n; i++) {
      if (!ok(i) || !ok(i - 1)) continue;
      const dx = X(i) - X(i - 1), dy = Y(i) - Y(i - 1);
      const len = Math.hypot(dx, dy);
      if (len === 0) continue;
      acc += len;
      if (acc < spacing) continue;
      acc = 0;
      const ang = Math.atan2(dy, dx);
      const s = 5.5 * r;
      ctx.save();
      ctx.translate(X(i), Y(i));
      ctx.rotate(ang);
      ctx.beginPath();
      ctx.moveTo(s, 0);
      ctx.lineTo(-s, -s * 0.75);
      ctx.lineTo(-s * 0.4, 0);
      ctx.lineTo(-s, s * 0.75);
      ctx.closePath();
      ctx.fill();
      ctx.restore();
    }
    // Start and end.
    const first = [...Array(n).keys()].find(ok);
    let last = null;
    for (let i = n - 1; i >= 0; i--) if (ok(i)) { last = i; break; }
    const dot = (i, color, label, side) => {
      ctx.fillStyle = color;
      ctx.strokeStyle = "#fff";
      ctx.lineWidth = 2 * r;
      ctx.beginPath();
      ctx.arc(X(i), Y(i), 6.5 * r, 0, 2 * Math.PI);
      ctx.fill();
      ctx.stroke();
      ctx.font = `600 ${12 * r}px system-ui, sans-serif`;
      ctx.fillStyle = color;
      // start label above-left, end label below-right (a closed loop puts them on one
      // spot), flipped where that would leave the plot
      const w = ctx.measureText(label).width;
      let dx = side * 9 * r;
      if (side < 0 && X(i) - 9 * r - w < u.bbox.left) dx = 9 * r;
      if (side > 0 && X(i) + 9 * r + w > u.bbox.left + u.bbox.width) dx = -9 * r;
      let dy = (side < 0 ? -8 : 17) * r;
      if (Y(i) + dy - 12 * r < u.bbox.top) dy = 17 * r;
      if (Y(i) + dy > u.bbox.top + u.bbox.height) dy = -8 * r;
      ctx.textAlign = dx < 0 ? "right" : "left";
      ctx.fillText(label, X(i) + dx, Y(i) + dy);
      ctx.textAlign = "left";
    };
    // Stops: the averaged position, and a circle as wide as the fixes' spread (RMS distance)
    for (const st of stops) {
      const cx = u.valToPos(st.east, "x", true), cy = u.valToPos(st.north, "y", true);
      const rad = Math.abs(u.valToPos(st.east + st.spread_m, "x", true) - cx);
      ctx.fillStyle = "rgba(47, 111, 222, 0.12)";
      ctx.strokeStyle = "rgba(29, 79, 168, 0.8)";
      ctx.lineWidth = 1.2 * r;
      ctx.setLineDash([4 * r, 3 * r]);
      ctx.beginPath();
      ctx.arc(cx, cy, Math.max(rad, 3 * r), 0, 2 * Math.PI);
      ctx.fill();
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.fillStyle = "#1d4fa8";
      ctx.beginPath();
      ctx.arc(cx, cy, 3.5 * r, 0, 2 * Math.PI);
      ctx.fill();
    }
    if (first != null) dot(first, "#1f8a4c", "start", -1);
    if (last != null && last !== first) dot(last, "#c62828", "end", 1);
    // The cursor time.
    const m = state.marker;
    if (m && Number.isFinite(m.east) && Number.isFinite(m.north)) {
      const mx = u.valToPos(m.east, "x", true), my = u.valToPos(m.north, "y", true);
      ctx.fillStyle = "rgba(211, 58, 44, 0.25)";
      ctx.beginPath();
      ctx.arc(mx, my, 11 * r, 0, 2 * Math.PI);
      ctx.fill();
      ctx.fillStyle = "#d33a2c";
      ctx.beginPath();
      ctx.arc(mx, my, 5 * r, 0, 2 * Math.PI);
      ctx.fill();
    }
    ctx.restore();
  }

  /** The event flags over the plot, where each event happened (placed after each draw). */
  function placeMarks() {
    const holder = marksEl;
    if (!holder || !u) return;
    const w = u.over.clientWidth, h = u.over.clientHeight;
    /** @type {{x: number, y: number, lane: number}[]} flags placed so far: one closer than MARK_PX goes a lane up */
    const placed = [];
    marks.forEach((m, i) => {
      const el = /** @type {HTMLElement} */ (holder.children[i]);
      if (!el) return;
      const x = u.valToPos(m.east, "x"), y = u.valToPos(m.north, "y");
      const inside = Number.isFinite(x) && Number.isFinite(y) && x >= 0 && x <= w && y >= 0 && y <= h;
      el.style.display = inside ? "block" : "none";
      if (!inside) return;
      let lane = 0;
      while (placed.some((p) => p.lane === lane && Math.abs(p.x - x) < MARK_PX + 6 && Math.abs(p.y - y) < MARK_PX)) lane++;
      placed.push({ x, y, lane });
      el.style.left = `${x}px`;
      el.style.top = `${y}px`;
      el.style.setProperty("--lane", String(lane));
    });
  }

  let box = fitRange(0, n - 1);
  const opts = {
    mode: 2,
    width,
    height,
    pxAlign: false,
    scales: { x: { time: false, auto: false }, y: { auto: false } },
    cursor: { drag: { setScale: false, x: false, y: false }, points: { show: false }, x: false, y: false },
    legend: { show: false },
    axes: [axis("east (m)"), axis("north (m)", { size: 62 })],
    series: [{}, { label: "track", stroke: "rgba(47, 111, 222, 0.55)", width: 1.6, paths: trackPath, points: { show: false } }],
    hooks: { draw: [drawOverlay, () => placeMarks()], ready: [() => refit()] },
  };
  const data = [null, [shown.east, shown.north]];
  let u = null;
  /** @type {HTMLElement | null} */
  let marksEl = null;
  function refit() {
    if (!u) return;
    const r = aspectRange(u, box);
    u.batch(() => {
      u.setScale("x", { min: r.x[0], max: r.x[1] });
      u.setScale("y", { min: r.y[0], max: r.y[1] });
    });
  }
  u = new uPlot(/** @type {any} */ (opts), /** @type {any} */ (data), host);
  marksEl = document.createElement("div");
  marksEl.className = "trace-marks";
  // a flag is clicked, not the track under it: keep its presses from the trace's own click
  for (const type of ["mousedown", "mouseup", "mousemove"]) {
    marksEl.addEventListener(type, (e) => {
      if (/** @type {HTMLElement} */ (e.target).closest(".flag")) e.stopPropagation();
    });
  }
  marksEl.addEventListener("click", (e) => {
    const mark = /** @type {HTMLElement} */ (e.target).closest(".trace-mark");
    if (!mark) return;
    e.stopPropagation();
    if (onMark) onMark(/** @type {string} */ (/** @type {HTMLElement} */ (mark).dataset.id));
  });
  u.over.append(marksEl);
  refit();

  // Hovering near the track moves the shared cursor to that moment.
  const nearest = (e) => {
    const rect = u.over.getBoundingClientRect();
    const px = e.clientX - rect.left, py = e.clientY - rect.top;
    let best = null, bestD = 14 * 14;
    const stride = Math.max(1, Math.floor(n / 4000));
    for (let i = 0; i < n; i += stride) {
      if (!Number.isFinite(shown.east[i]) || !Number.isFinite(shown.north[i])) continue;
      const dx = u.valToPos(shown.east[i], "x") - px, dy = u.valToPos(shown.north[i], "y") - py;
      const d = dx * dx + dy * dy;
      if (d < bestD) {
        bestD = d;
        best = i;
      }
    }
    return best;
  };
  u.over.addEventListener("mousemove", (e) => {
    const i = nearest(e);
    state.hoverIdx = i;
    if (onHoverTime) onHoverTime(i == null ? null : track.t[i]);
  });
  u.over.addEventListener("mouseleave", () => {
    state.hoverIdx = null;
    if (onHoverTime) onHoverTime(null);
  });
  u.over.addEventListener("click", (e) => {
    const i = nearest(e);
    if (i != null && onPick) onPick(track.t[i]);
  });
  u.over.style.cursor = "crosshair";

  return {
    u,
    /** A new or grown track (the live page adds fixes as they come): refit and redraw. */
    setTrack(next) {
      track = next;
      n = track.t.length;
      shown = atRest();
      if (!state.window) box = fitRange(0, n - 1);
      u.setData(/** @type {any} */ ([null, [shown.east, shown.north]]), false);
      refit();
    },
    /**
     * Where the box stood still: each stop's span on the t axis, its averaged position (east,
     * north, m) and its spread (m); the samples inside are drawn at that position.
     * @param {typeof stops} next
     */
    setStops(next) {
      stops = next || [];
      shown = atRest();
      if (!state.window) box = fitRange(0, n - 1);
      u.setData(/** @type {any} */ ([null, [shown.east, shown.north]]), false);
      refit();
    },
    /** The drawn position at sample i (a stop's averaged one inside a stop). @param {number} i */
    shownAt(i) {
      return { east: shown.east[i], north: shown.north[i] };
    },
    /** Event flags at their places (letter by kind, colour by severity, label on hover).
     * @param {typeof marks} next @param {(id: string) => void} [handler] */
    setMarks(next, handler) {
      marks = next || [];
      if (handler) onMark = handler;
      if (!marksEl) return;
      marksEl.innerHTML = marks
        .map((m) => `<div class="trace-mark${m.selected ? " selected" : ""}${m.reviewed ? " reviewed" : ""}" data-id="${esc(String(m.id))}">`
          + `<span class="flag" role="button" tabindex="-1" aria-label="${esc(m.title)}">${esc(m.letter)}</span><span class="tip">${esc(m.title)}</span></div>`)
        .join("");
      // colours through the CSSOM: the page's Content-Security-Policy refuses style attributes in markup
      marks.forEach((m, i) => {
        const el = /** @type {HTMLElement} */ (marksEl.children[i]);
        el.style.setProperty("--sev", m.color);
        el.style.setProperty("--sev-ink", m.ink || "#fff");
      });
      placeMarks();
    },
    get length() {
      return n;
    },
    setMarker(pos) {
      state.marker = pos;
      u.redraw(false, false);
    },
    /** Fit to the part of the track inside the time window (the zoom of the time charts). */
    setWindow(t0, t1, full) {
      if (full) {
        state.window = null;
        box = fitRange(0, n - 1);
      } else {
        state.window = [t0, t1];
        let i0 = track.t.findIndex((t) => t >= t0);
        let i1 = n - 1;
        while (i1 > 0 && track.t[i1] > t1) i1--;
        if (i0 < 0) i0 = n - 1;
        box = i1 >= i0 ? fitRange(i0, i1) : fitRange(0, n - 1);
      }
      refit();
    },
    setSize(size) {
      u.setSize(size);
      refit();
    },
    destroy() {
      u.destroy();
    },
  };
}

/** A chart's frame: a title with its live readout, and the host uPlot draws into. */
export function chartPanel(id, title, testid = "") {
  return `<section class="chart-panel" id="${id}"${testid ? ` data-testid="${testid}"` : ""}><h3>${esc(title)}<span class="readout"></span></h3><div class="chart-host"></div></section>`;
}

/** The right column: one chart panel per entry of the fields table. */
export function panelsHtml() {
  return PANELS.map((p) => chartPanel(p.id, panelTitle(p), `chart-${p.key}`)).join("");
}
