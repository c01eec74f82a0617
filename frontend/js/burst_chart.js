// An event burst as its own waveform chart: the accelerometer channels and |a| at the burst's
// rate, time in ms from the trigger, the pre-trigger part (from the firmware's ring buffer)
// shaded, the samples at the part's rail marked, in g or m/s^2. A burst has its own time axis
// (milliseconds, not the recording's seconds), so it is not one of the page's TimeGroup charts.

import uPlot from "../vendor/uplot/uPlot.esm.js";
import { num, esc } from "./format.js";

/** @typedef {import("./contract.js").BurstSamples} BurstSamples */
/** @typedef {import("./contract.js").BurstInfo} BurstInfo */

export const G0_MPS2 = 9.80665; // standard gravity (ingest/hardware.py's g), m/s^2 per g
/** @type {Record<string, "g" | "m/s²">} */
export const BURST_UNITS = { g: "g", mps2: "m/s²" };

const CHANNEL_STYLE = {
  acc_x: { label: "X (forward)", color: "#d62728" },
  acc_y: { label: "Y (left)", color: "#2ca02c" },
  acc_z: { label: "Z (up)", color: "#1f77b4" },
  acc_x2: { label: "X2 (second part)", color: "#f4a3a3", dash: [5, 3] },
};
const NORM_STYLE = { label: "|a|", color: "#1d2330" };
const SATURATED_COLOR = "#c62828";

/**
 * The waveform's columns in `unit` ("g" or "mps2"): [t_ms, ...channels, |a|], and per drawn
 * series (channels, then |a|) which samples sit at the rail (|a| is saturated where any of
 * X, Y, Z is). |a| is over X, Y, Z as ingest.bursts.acc_norm_g takes it (X2 is redundant).
 * @param {BurstSamples} b @param {string} unit
 */
export function burstColumns(b, unit) {
  const k = unit === "mps2" ? G0_MPS2 : 1;
  const xyz = ["acc_x", "acc_y", "acc_z"].map((c) => b.acc_channels.indexOf(c));
  const scaled = b.acc_g.map((col) => col.map((v) => (v == null ? null : v * k)));
  const norm = b.t_ms.map((_t, i) => {
    if (xyz.some((c) => c < 0 || b.acc_g[c][i] == null)) return null;
    return Math.hypot(...xyz.map((c) => b.acc_g[c][i])) * k;
  });
  const normSat = b.t_ms.map((_t, i) => xyz.some((c) => c >= 0 && b.acc_saturated[c][i]));
  return { data: [b.t_ms, ...scaled, norm], saturated: [...b.acc_saturated, normSat] };
}

/** Why the firmware stored the burst, in words. @param {BurstInfo} b */
export const burstReason = (b) => (b.reason === "free_fall" ? "free fall" : b.reason);

/** The burst's figures in a line: the part, the rate, the peak (a lower bound when saturated). @param {BurstInfo} b */
export function burstFigures(b) {
  const peak = b.peak_g == null ? "–" : b.peak_is_lower_bound ? `≥ ${num(b.peak_g, 2)} g (saturated)` : `${num(b.peak_g, 2)} g`;
  return [
    `${b.part} ±${num(b.range_g, 1)} g`,
    `${num(b.rate_hz, 0)} Hz`,
    `peak |a| ${peak}`,
    b.saturated_samples ? `${b.saturated_samples} samples at the rail` : "",
    b.samples_lost ? `${b.samples_lost} samples lost` : "",
  ].filter(Boolean).join(" · ");
}

/**
 * Draw a burst into `host`; `unit` "g" or "mps2". Returns {u, setUnit(unit), setSize, destroy}.
 * @param {HTMLElement} host @param {BurstSamples} burst
 * @param {{unit?: string, width: number, height: number, legendHost?: Element}} opts
 */
export function burstChart(host, burst, { unit = "g", width, height, legendHost }) {
  let current = unit;
  let cols = burstColumns(burst, current);
  const names = [...burst.acc_channels, "norm"];
  const styles = names.map((n) => (n === "norm" ? NORM_STYLE : CHANNEL_STYLE[n] || { label: n, color: "#888" }));
  const unitText = () => BURST_UNITS[current];

  /** Pre-trigger part shaded, the trigger at 0 ms, the part's range as dashed lines. */
  function drawUnder(u) {
    const ctx = u.ctx;
    const { left, top, width: w, height: h } = u.bbox;
    const x0 = u.valToPos(burst.t_ms[0], "x", true);
    const xTrig = u.valToPos(0, "x", true);
    ctx.save();
    ctx.fillStyle = "rgba(120, 130, 150, 0.13)";
    const a = Math.max(left, x0), b = Math.min(left + w, xTrig);
    if (b > a) ctx.fillRect(a, top, b - a, h);
    ctx.font = `${11 * uPlot.pxRatio}px system-ui, sans-serif`;
    ctx.fillStyle = "#4a5366";
    if (b - a > 80 * uPlot.pxRatio) ctx.fillText("pre-trigger", a + 6 * uPlot.pxRatio, top + 14 * uPlot.pxRatio);
    ctx.strokeStyle = "#4a5366";
    ctx.lineWidth = uPlot.pxRatio;
    ctx.setLineDash([4 * uPlot.pxRatio, 3 * uPlot.pxRatio]);
    if (xTrig >= left && xTrig <= left + w) {
      ctx.beginPath();
      ctx.moveTo(xTrig, top);
      ctx.lineTo(xTrig, top + h);
      ctx.stroke();
    }
    const k = current === "mps2" ? G0_MPS2 : 1;
    ctx.strokeStyle = "rgba(198, 40, 40, 0.5)";
    for (const rail of [burst.range_g * k, -burst.range_g * k]) {
      const y = u.valToPos(rail, "y", true);
      if (y < top || y > top + h) continue;
      ctx.beginPath();
      ctx.moveTo(left, y);
      ctx.lineTo(left + w, y);
      ctx.stroke();
    }
    ctx.restore();
  }

  /** Samples at the part's rail: a red ring on each (the true value is beyond it). */
  function drawSaturated(u) {
    const ctx = u.ctx;
    const r = 2.6 * uPlot.pxRatio;
    ctx.save();
    ctx.strokeStyle = SATURATED_COLOR;
    ctx.lineWidth = 1.2 * uPlot.pxRatio;
    cols.saturated.forEach((sat, si) => {
      if (!u.series[si + 1].show) return;
      const ys = cols.data[si + 1];
      for (let i = 0; i < sat.length; i++) {
        if (!sat[i] || ys[i] == null) continue;
        const x = u.valToPos(burst.t_ms[i], "x", true), y = u.valToPos(ys[i], "y", true);
        ctx.beginPath();
        ctx.arc(x, y, r, 0, 2 * Math.PI);
        ctx.stroke();
      }
    });
    ctx.restore();
  }

  const opts = {
    width,
    height,
    pxAlign: false,
    scales: { x: { time: false }, y: { auto: true } },
    cursor: { y: false, drag: { x: true, y: false, setScale: true }, points: { size: 6 } },
    legend: { live: true, ...(legendHost ? { mount: (_u, el) => legendHost.append(el) } : {}) },
    axes: [
      { label: "time from the trigger (ms)", stroke: "#4a5366", grid: { stroke: "#e6e9ef" } },
      { label: `acceleration (${unitText()})`, stroke: "#4a5366", size: 58, grid: { stroke: "#e6e9ef" } },
    ],
    series: [
      { label: "t", value: (_u, v) => (v == null ? "–" : `${num(v, 2)} ms`) },
      ...styles.map((s) => ({
        label: s.label,
        stroke: s.color,
        width: s === NORM_STYLE ? 1.8 : 1.3,
        ...(s.dash ? { dash: s.dash } : {}),
        points: { show: false },
        value: (_u, v) => (v == null ? "–" : `${num(v, current === "g" ? 3 : 2)} ${unitText()}`),
      })),
    ],
    hooks: { drawClear: [drawUnder], draw: [drawSaturated] },
  };
  const u = new uPlot(/** @type {any} */ (opts), /** @type {any} */ (cols.data), host);
  host.dataset.unit = current;
  return {
    u,
    /** @param {string} next "g" or "mps2" */
    setUnit(next) {
      if (next === current || !(next in BURST_UNITS)) return;
      current = next;
      cols = burstColumns(burst, current);
      u.axes[1].label = `acceleration (${unitText()})`;
      host.dataset.unit = current;
      u.setData(/** @type {any} */ (cols.data));
      u.redraw(true, true);
    },
    /** Per drawn series (the channels, then |a|), the samples at the part's rail. */
    saturated: () => cols.saturated,
    /** @param {{width: number, height: number}} size */
    setSize: (size) => u.setSize(size),
    destroy: () => u.destroy(),
  };
}

/** A burst's row in a list: a button that opens its chart. @param {BurstInfo} b @param {number} tInRecS @param {boolean} open */
export function burstRow(b, tInRecS, open) {
  const sat = b.saturated_samples > 0;
  return `<li><button type="button" class="burst-open${open ? " open" : ""}" data-burst="${b.burst_index}" data-t="${tInRecS}">
      <b>${esc(burstReason(b))}</b> at <span class="mono">${esc(num(tInRecS, 2))} s</span>
      <span class="muted">${esc(burstFigures(b))}</span>${sat ? ` <span class="badge sat">saturated</span>` : ""}</button></li>`;
}
