// The trip's event table: sortable by any column, filtered by kind and severity (kept in the
// URL), the figures with their units and how they were obtained ("indicative (5 Hz)",
// ">= 1.7 g (saturated)"), the place and the UTC time; a row selects the event (map, time axis)
// and links to the recording at that moment; "reviewed" and a note per event (review.js, the
// same as on the recording page).

import { duration, esc, num, utc } from "./format.js";
import { KINDS, SEVERITIES, kindStyle } from "./tripmap.js";
import { canReview, reviewHtml, wireReview } from "./review.js";

/** @typedef {import("./contract.js").TripEvent} TripEvent */

const SEVERITY_ORDER = { high: 3, medium: 2, low: 1 };

/** How the figures were obtained, in words. @param {TripEvent} e */
export function qualityText(e) {
  if (e.quality === "indicative") return `indicative (${num(e.rate_hz ?? 5, 0)} Hz)`;
  if (e.quality === "saturated") return "saturated (lower bounds)";
  return `measured (${esc(e.source)}${e.rate_hz ? `, ${num(e.rate_hz, 0)} Hz` : ""})`;
}

const lowerBound = (e) => (e.saturated ? "≥ " : "");

/** The figures of the event's kind, each with its unit. @param {TripEvent} e */
export function figuresText(e) {
  const out = [];
  if (e.kind === "shock") {
    if (e.peak_dynamic_g != null) out.push(`peak |a − g| ${lowerBound(e)}${num(e.peak_dynamic_g, 2)} g`);
    if (e.peak_g != null) out.push(`peak |a| ${lowerBound(e)}${num(e.peak_g, 2)} g`);
    if (e.duration_ms != null && e.quality !== "indicative") out.push(`${num(e.duration_ms, 1)} ms`);
    if (e.delta_v_mps != null && e.quality !== "indicative") out.push(`Δv ${lowerBound(e)}${num(e.delta_v_mps, 2)} m/s`);
    if (e.saturated_ms) out.push(`saturated ${num(e.saturated_ms, 1)} ms`);
  } else if (e.kind === "drop") {
    if (e.height_m != null) out.push(`height ${num(e.height_m, 2)} m`);
    if (e.fall_time_s != null) out.push(`free fall ${num(e.fall_time_s * 1000, 0)} ms`);
    if (e.impact_delta_v_mps != null && e.quality !== "indicative") out.push(`impact Δv ${e.impact_peak_g != null && e.saturated ? "≥ " : ""}${num(e.impact_delta_v_mps, 2)} m/s`);
  } else if (e.kind === "tilt") {
    if (e.max_tilt_deg != null) out.push(`max ${num(e.max_tilt_deg, 0)}°`);
    if (e.duration_s != null) out.push(esc(duration(e.duration_s)));
    if (e.side_up) out.push(`${esc(e.side_up)} up`);
    if (e.upside_down) out.push("upside down");
    if (e.tip_over) out.push("tipped over");
  }
  if (e.struck_face) out.push(`face ${esc(e.struck_face)}`);
  return out.join(" · ");
}

/** @param {TripEvent} e */
export function placeText(e) {
  const p = e.place;
  if (!p) return "–";
  const name = p.name ? `${p.name}${p.country_code ? `, ${p.country_code}` : ""}` : "";
  const off = p.distance_km != null && p.name ? ` (${num(p.distance_km, 1)} km)` : "";
  return `${name}${off}` || `${num(p.lat_deg, 4)}, ${num(p.lon_deg, 4)}`;
}

/** The recording page at the event's time. @param {TripEvent} e */
export function recordingLink(e) {
  if (e.recording_id == null) return null;
  const t = e.t_recording_s != null ? `t=${Math.max(0, e.t_recording_s).toFixed(2)}&` : "";
  return `#/recordings/${e.recording_id}?${t}event=${e.id}`;
}

const COLUMNS = [
  { key: "t", label: "UTC time", sort: (e) => e.t_s },
  { key: "kind", label: "Kind", sort: (e) => e.kind },
  { key: "severity", label: "Severity", sort: (e) => SEVERITY_ORDER[e.severity] ?? 0 },
  { key: "verdict", label: "Verdict", sort: (e) => e.verdict },
  { key: "figure", label: "Figure (measured as)", sort: (e) => e.peak_dynamic_g ?? e.height_m ?? e.max_tilt_deg ?? 0 },
  { key: "details", label: "Figures", sort: (e) => e.kind },
  { key: "place", label: "Place", sort: (e) => placeText(e) },
  { key: "review", label: "Review", sort: (e) => (e.review.reviewed ? 1 : 0) },
];

export class EventTable {
  /**
   * @param {HTMLElement} host
   * @param {{fleetId: number, onSelect: (id: number) => void, onParams: (p: {kind: string, severity: string, sort: string, dir: string}) => void}} opts
   *   `fleetId`: the trip's fleet, where the role decides whether the reviews are editable
   */
  constructor(host, opts) {
    this.host = host;
    this.opts = opts;
    /** @type {TripEvent[]} */
    this.events = [];
    this.state = { kind: "", severity: "", sort: "t", dir: "asc" };
    this.selected = null;
    host.innerHTML = `<div class="filters event-filters">
        <label>Kind <select name="kind"><option value="">all kinds</option>${Object.entries(KINDS).map(([k, s]) => `<option value="${k}">${s.label}</option>`).join("")}</select></label>
        <label>Severity <select name="severity"><option value="">all severities</option>${Object.entries(SEVERITIES).map(([k, s]) => `<option value="${k}">${s.label}</option>`).join("")}</select></label>
        <span class="muted count"></span></div>
      <div class="table-scroll"><table class="data" id="events-table"><thead></thead><tbody></tbody></table></div>
      <p class="empty-note muted" hidden></p>`;
    this.kindSel = host.querySelector('select[name="kind"]');
    this.sevSel = host.querySelector('select[name="severity"]');
    this.kindSel.addEventListener("change", () => this.setFilter({ kind: this.kindSel.value }));
    this.sevSel.addEventListener("change", () => this.setFilter({ severity: this.sevSel.value }));
    host.querySelector("thead").addEventListener("click", (e) => {
      const th = e.target.closest("th[data-key]");
      if (!th) return;
      const key = th.dataset.key;
      this.state.dir = this.state.sort === key && this.state.dir === "asc" ? "desc" : "asc";
      this.state.sort = key;
      this.changed();
    });
    const body = host.querySelector("tbody");
    body.addEventListener("click", (e) => {
      if (e.target.closest("a, input, textarea, button, label")) return;
      const tr = e.target.closest("tr[data-event]");
      if (tr) this.opts.onSelect(Number(tr.dataset.event));
    });
    this.editable = canReview(opts.fleetId);
    wireReview(body, {
      rowSelector: "tr[data-event]",
      idOf: (tr) => Number(tr.dataset.event),
      onSaved: (saved) => {
        const i = this.events.findIndex((e) => e.id === saved.id);
        if (i >= 0) this.events[i] = saved;
        this.host.querySelector(`tr[data-event="${saved.id}"]`)?.classList.toggle("reviewed", saved.review.reviewed);
      },
    });
  }

  /** @param {{kind?: string, severity?: string, sort?: string, dir?: string}} p */
  setParams(p) {
    Object.assign(this.state, Object.fromEntries(Object.entries(p).filter(([, v]) => v != null)));
    this.kindSel.value = this.state.kind;
    this.sevSel.value = this.state.severity;
    this.render();
  }

  /** @param {{kind?: string, severity?: string}} p */
  setFilter(p) {
    Object.assign(this.state, p);
    this.changed();
  }

  changed() {
    this.opts.onParams({ ...this.state });
    this.render();
  }

  /** @param {TripEvent[]} events */
  setEvents(events) {
    this.events = events;
    this.render();
  }

  /** @param {number | null} id */
  select(id) {
    this.selected = id;
    this.host.querySelectorAll("tr[data-event]").forEach((tr) => tr.classList.toggle("selected", Number(tr.dataset.event) === id));
    const tr = this.host.querySelector(`tr[data-event="${id}"]`);
    tr?.scrollIntoView?.({ block: "nearest" });
  }

  visible() {
    const { kind, severity, sort, dir } = this.state;
    const col = COLUMNS.find((c) => c.key === sort) || COLUMNS[0];
    const sign = dir === "desc" ? -1 : 1;
    return this.events
      .filter((e) => (!kind || e.kind === kind) && (!severity || e.severity === severity))
      .sort((a, b) => {
        const x = col.sort(a);
        const y = col.sort(b);
        return (x < y ? -sign : x > y ? sign : 0) || (a.t_s - b.t_s) * sign;
      });
  }

  render() {
    const { sort, dir } = this.state;
    this.host.querySelector("thead").innerHTML = `<tr>${COLUMNS.map(
      (c) =>
        `<th class="sortable" data-key="${c.key}" ${sort === c.key ? `aria-sort="${dir === "asc" ? "ascending" : "descending"}"` : ""} title="Sort by ${c.label.toLowerCase()}">${c.label}</th>`,
    ).join("")}<th>Open</th></tr>`;
    const rows = this.visible();
    const note = this.host.querySelector(".empty-note");
    this.host.querySelector(".count").textContent = `${rows.length} of ${this.events.length} shown`;
    note.hidden = rows.length > 0;
    note.textContent = this.events.length ? "No event matches these filters." : "No shocks, drops or tilts on this trip.";
    this.host.querySelector("tbody").innerHTML = rows.map((e) => this.rowHtml(e)).join("");
    if (this.selected != null) this.select(this.selected);
  }

  /** @param {TripEvent} e */
  rowHtml(e) {
    const k = kindStyle(e.kind);
    const link = recordingLink(e);
    const verdict = e.verdict === "fail" ? "bad" : e.verdict === "pass" ? "ok" : "warn";
    return `<tr class="link${e.review.reviewed ? " reviewed" : ""}" data-event="${e.id}" data-kind="${esc(e.kind)}" data-severity="${esc(e.severity)}">
      <td class="mono" title="trip time ${esc(duration(e.t_s))}">${esc(e.utc_ms != null ? utc(e.utc_ms) : `+${duration(e.t_s)} (clock not set)`)}</td>
      <td><span class="ev-mark sev-${esc(e.severity)}">${k.letter}</span> ${esc(k.label)}</td>
      <td><span class="sev-dot sev-${esc(e.severity)}"></span>${esc(e.severity)}</td>
      <td><span class="badge ${verdict}" title="${esc(e.assessment?.reason || "")}">${esc(e.verdict)}</span></td>
      <td><b class="figure">${esc(e.label)}</b><div class="quality muted">${qualityText(e)}</div></td>
      <td class="details">${figuresText(e)}</td>
      <td>${esc(placeText(e))}</td>
      <td class="review">${reviewHtml(e, this.editable)}</td>
      <td>${link ? `<a href="${link}" title="The recording at this moment">recording</a>` : "–"}</td></tr>`;
  }
}
