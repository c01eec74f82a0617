// The whole trip on one time axis: what was recorded at its own scale, the idle spans between
// segments (the board slept, the box was still) compressed to a fixed width and labelled
// ("idle 3 h 12 min"), the legs as a strip coloured and lettered by mode, events as marks by
// kind and severity. One SVG, drawn again only when the data, the width or the selection change.

import { duration, esc } from "./format.js";
import { kindStyle, modeStyle, severityStyle } from "./tripmap.js";

const IDLE_PX = 100; // an idle span is drawn at most this wide, whatever its length
const HEIGHT_PX = 96;

/**
 * A piecewise-linear scale of trip seconds to pixels: recorded time linear, each idle span at
 * most IDLE_PX wide.
 * @param {number} startS @param {number} endS
 * @param {{start_s: number, end_s: number, kind?: string}[]} idle
 * @param {number} widthPx
 */
export function compressedScale(startS, endS, idle, widthPx) {
  const spans = idle
    .filter((s) => s.end_s > s.start_s)
    .map((s) => ({ ...s, start_s: Math.max(startS, s.start_s), end_s: Math.min(endS, s.end_s) }))
    .filter((s) => s.end_s > s.start_s)
    .sort((a, b) => a.start_s - b.start_s);
  const idleS = spans.reduce((a, s) => a + (s.end_s - s.start_s), 0);
  const recordedS = Math.max(1e-9, endS - startS - idleS);
  let k = Math.max(0, widthPx - spans.length * IDLE_PX) / recordedS; // px per recorded second
  const widths = spans.map((s) => Math.min(IDLE_PX, (s.end_s - s.start_s) * k));
  k = Math.max(0, widthPx - widths.reduce((a, w) => a + w, 0)) / recordedS;
  // Breakpoints [t_s, x_px] at every idle span's edges.
  const knots = [[startS, 0]];
  let x = 0;
  let t = startS;
  spans.forEach((s, i) => {
    x += (s.start_s - t) * k;
    knots.push([s.start_s, x]);
    x += widths[i];
    knots.push([s.end_s, x]);
    t = s.end_s;
  });
  knots.push([endS, x + (endS - t) * k]);
  /** @param {number} ts */
  const toPx = (ts) => {
    if (ts <= knots[0][0]) return 0;
    for (let i = 1; i < knots.length; i++) {
      const [t1, x1] = knots[i];
      const [t0, x0] = knots[i - 1];
      if (ts <= t1) return t1 === t0 ? x1 : x0 + ((ts - t0) / (t1 - t0)) * (x1 - x0);
    }
    return knots[knots.length - 1][1];
  };
  return { toPx, spans, widths };
}

/**
 * @typedef {{start_s: number, end_s: number, kind?: string}} IdleSpan
 * @typedef {{mode: string, start_s: number, end_s: number}} AxisLeg
 * @typedef {{id: number, kind: string, severity: string, t_s: number, title: string}} AxisEvent
 * @typedef {{start_s: number, end_s: number, utc_ms?: number | null}} AxisSegment
 */

export class TripAxis {
  /**
   * @param {HTMLElement} host
   * @param {{onSelectEvent?: (id: number) => void}} [opts]
   */
  constructor(host, opts = {}) {
    this.host = host;
    this.onSelectEvent = opts.onSelectEvent || (() => {});
    this.data = null;
    this.selected = null;
    this.width = 0;
    this.resize = new ResizeObserver(() => {
      if (this.host.clientWidth !== this.width) this.draw();
    });
    this.resize.observe(host);
    host.addEventListener("click", (e) => {
      const mark = /** @type {HTMLElement} */ (e.target).closest?.("[data-event]");
      if (mark) this.onSelectEvent(Number(mark.getAttribute("data-event")));
    });
  }

  /**
   * @param {{start_s: number, end_s: number, start_utc_ms: number | null, idle: IdleSpan[], legs: AxisLeg[],
   *   events: AxisEvent[], segments: AxisSegment[]}} data
   */
  set(data) {
    this.data = data;
    this.draw();
  }

  /** @param {number | null} id */
  select(id) {
    this.selected = id;
    this.draw();
  }

  draw() {
    const d = this.data;
    this.width = this.host.clientWidth;
    if (!d || this.width < 50) return;
    const W = this.width;
    const pad = 8;
    const { toPx, spans, widths } = compressedScale(d.start_s, d.end_s, d.idle, W - 2 * pad);
    const x = (t) => pad + toPx(t);
    const utcAt = (t) => (d.start_utc_ms != null ? d.start_utc_ms + (t - d.start_s) * 1000 : null);
    const parts = [];
    // Legs strip (y 8-34): colour, dash-hatched for all but road, and the mode's name where it fits.
    for (const leg of d.legs) {
      const s = modeStyle(leg.mode);
      const x0 = x(leg.start_s);
      const w = Math.max(1, x(leg.end_s) - x0);
      const label = w > 8 * s.short.length + 8 ? s.short : w > 14 ? s.letter : "";
      parts.push(`<g class="axis-leg" data-mode="${esc(leg.mode)}"><title>${esc(s.label)}: ${esc(duration(leg.end_s - leg.start_s))}</title>
        <rect x="${x0}" y="8" width="${w}" height="26" fill="${s.color}" opacity="0.85"/>
        ${s.dash ? `<line x1="${x0}" y1="31" x2="${x0 + w}" y2="31" stroke="#fff" stroke-width="3" stroke-dasharray="${s.dash}"/>` : ""}
        ${label ? `<text x="${x0 + w / 2}" y="25" text-anchor="middle" fill="#fff" font-size="11">${esc(label)}</text>` : ""}</g>`);
    }
    // Idle spans: hatched, labelled with their length.
    spans.forEach((s, i) => {
      const x0 = x(s.start_s);
      const w = widths[i];
      const off = s.kind === "off";
      const text = `${off ? "off" : "idle"} ${duration(s.end_s - s.start_s)}`;
      const why = off ? "the board had restarted: nothing is known of this time" : "the board slept; the box was still";
      parts.push(`<g class="axis-idle" data-kind="${off ? "off" : "idle"}"><title>${esc(text)} (${why})</title>
        <rect x="${x0}" y="4" width="${w}" height="52" fill="url(#idle-hatch)" stroke="${off ? "#c62828" : "#b9c0cc"}"/>
        ${w > 5.6 * text.length + 4 ? `<text x="${x0 + w / 2}" y="50" text-anchor="middle" font-size="10" fill="#5d6677">${esc(text)}</text>` : ""}</g>`);
    });
    // Events (y 38-56): a lettered mark coloured by severity; the selected one gets a cursor line.
    for (const ev of d.events) {
      const cx = x(ev.t_s);
      const sel = ev.id === this.selected;
      if (sel) parts.push(`<line class="axis-cursor" x1="${cx}" y1="2" x2="${cx}" y2="${HEIGHT_PX - 24}" stroke="#d33a2c" stroke-width="2"/>`);
      parts.push(`<g class="axis-event${sel ? " selected" : ""}" data-event="${ev.id}"><title>${esc(ev.title)}</title>
        <circle cx="${cx}" cy="47" r="${sel ? 9 : 7.5}" fill="${severityStyle(ev.severity).color}" stroke="${sel ? "#1d2330" : "#fff"}" stroke-width="${sel ? 2 : 1}"/>
        <text x="${cx}" y="51" text-anchor="middle" font-size="10" font-weight="700" fill="#fff">${esc(kindStyle(ev.kind).letter)}</text></g>`);
    }
    // Time labels: the UTC (or trip) time at each recorded stretch's start, and the end.
    const edges = [d.start_s, ...spans.map((s) => s.end_s), d.end_s];
    let lastX = -1e9;
    edges.forEach((t, i) => {
      const px = x(t);
      const end = i === edges.length - 1;
      if (!end && px - lastX < 70) return;
      if (end && px - lastX < 40) return;
      lastX = px;
      const u = utcAt(t);
      const text = u != null ? new Date(u).toISOString().slice(11, 16) + (i === 0 ? " UTC" : "") : `+${duration(t - d.start_s)}`;
      parts.push(`<line x1="${px}" y1="58" x2="${px}" y2="64" stroke="#5d6677"/><text x="${px}" y="78" text-anchor="${end ? "end" : i === 0 ? "start" : "middle"}" font-size="11" fill="#5d6677">${esc(text)}</text>`);
    });
    this.host.innerHTML = `<svg width="${W}" height="${HEIGHT_PX}" role="img" aria-label="The trip's time axis">
      <defs><pattern id="idle-hatch" width="6" height="6" patternUnits="userSpaceOnUse" patternTransform="rotate(45)">
        <rect width="6" height="6" fill="#f3f5f8"/><line x1="0" y1="0" x2="0" y2="6" stroke="#d5dae3" stroke-width="2"/></pattern></defs>
      <line x1="${pad}" y1="58" x2="${W - pad}" y2="58" stroke="#5d6677"/>
      ${parts.join("")}</svg>`;
  }

  dispose() {
    this.resize.disconnect();
  }
}
