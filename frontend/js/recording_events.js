// A recording's events (shocks, drops, tilts: GET /api/recordings/{id}/events) as the
// recording page shows them: flags on the charts' time axis (letter by kind, colour by
// severity), the list under the charts, and the window around an event that the charts zoom
// to and the 3D view replays (before, impact, after).

import { esc, num } from "./format.js";
import { reviewHtml } from "./review.js";

/** @typedef {import("./contract.js").Event} Event */

/** A letter per kind, so flags are told apart without colour. */
export const EVENT_KINDS = {
  shock: { letter: "S", text: "shock" },
  drop: { letter: "D", text: "drop" },
  tilt: { letter: "T", text: "tilt" },
};
/** The profile's severity (docs/events.md "Event profiles"): high fails it. */
export const SEVERITIES = {
  high: { color: "#c62828", ink: "#fff", text: "high (fails the profile)" },
  medium: { color: "#ef6c00", ink: "#fff", text: "medium" },
  low: { color: "#f9c74f", ink: "#1d2330", text: "low" },
};
const OTHER = { letter: "?", text: "event", color: "#607d8b", ink: "#fff" };

export const REPLAY_BEFORE_S = 3; // the 3D replay starts this long before the event...
export const REPLAY_AFTER_S = 3; // ...and runs this long after its end
export const ZOOM_MARGIN_S = 6; // the charts show the event with this much either side

/** @param {Event} ev */
export const kindStyle = (ev) => EVENT_KINDS[ev.kind] || { ...OTHER, text: String(ev.kind) };
/** @param {Event} ev */
export const severityStyle = (ev) => SEVERITIES[ev.severity] || OTHER;

/**
 * The event on the recording's t_s axis: its start, the moment to stop the replay at (a drop's
 * impact, a shock's peak, a tilt's maximum) and its end. Null where the event has no place on it.
 * @param {Event} ev
 * @returns {{start: number, key: number, end: number} | null}
 */
export function eventSpan(ev) {
  if (ev.t_recording_s == null) return null;
  const start = ev.t_recording_s;
  const onRec = (/** @type {number | null | undefined} */ tripS) => (tripS == null ? null : start + (tripS - ev.t_s));
  const key = onRec(ev.t_impact_s) ?? onRec(ev.t_peak_s) ?? onRec(ev.t_max_s) ?? start;
  const end = onRec(ev.end_s) ?? (ev.duration_s != null ? start + ev.duration_s : Math.max(key, start));
  return { start, key, end: Math.max(end, key) };
}

/** What the event was, in words: kind, headline figure, face. @param {Event} ev */
export function eventTitle(ev) {
  const face = ev.struck_face ? ` · ${ev.struck_face.split(" ")[0]} face` : "";
  return `${kindStyle(ev).text}: ${ev.label || "–"}${face} · ${ev.severity}`;
}

/** The flags for TimeGroup.setMarks. @param {Event[]} events @param {number | null} selectedId */
export function eventMarks(events, selectedId) {
  return events
    .map((ev) => ({ ev, span: eventSpan(ev) }))
    .filter(({ span }) => span)
    .map(({ ev, span }) => ({
      id: ev.id,
      t_s: /** @type {{key: number}} */ (span).key,
      letter: kindStyle(ev).letter,
      color: severityStyle(ev).color,
      ink: severityStyle(ev).ink,
      title: `${eventTitle(ev)}${ev.review?.reviewed ? " · reviewed" : ""}`,
      selected: ev.id === selectedId,
      reviewed: Boolean(ev.review?.reviewed),
    }));
}

/** The figures of one event, with their units, for its row. @param {Event} ev */
export function eventFigures(ev) {
  const parts = [];
  if (ev.kind === "shock") {
    if (ev.peak_dynamic_g != null) parts.push(`|a − g| ${ev.saturated ? "≥ " : ""}${num(ev.peak_dynamic_g, 2)} g`);
    if (ev.duration_ms != null) parts.push(`${num(ev.duration_ms, 1)} ms`);
    if (ev.delta_v_mps != null) parts.push(`Δv ${ev.saturated ? "≥ " : ""}${num(ev.delta_v_mps, 2)} m/s`);
  } else if (ev.kind === "drop") {
    if (ev.height_m != null) parts.push(`height ${num(ev.height_m, 2)} m`);
    if (ev.fall_time_s != null) parts.push(`fall ${num(ev.fall_time_s * 1000, 0)} ms`);
  } else if (ev.kind === "tilt") {
    if (ev.max_tilt_deg != null) parts.push(`max ${num(ev.max_tilt_deg, 1)}°`);
    if (ev.duration_s != null) parts.push(`for ${num(ev.duration_s, 1)} s`);
    if (ev.side_up) parts.push(`${ev.side_up} up`);
    if (ev.tip_over) parts.push("tipped over");
  }
  if (ev.indicative) parts.push("indicative (5 Hz)");
  else if (ev.saturated) parts.push("saturated: lower bounds");
  return parts.join(" · ");
}

/**
 * Colour the severity badges of `root` (eventListHtml's) through the CSSOM: the page's
 * Content-Security-Policy refuses style attributes in markup.
 * @param {HTMLElement} root
 */
export function paintSeverities(root) {
  root.querySelectorAll("i.sev[data-bg]").forEach((el) => {
    const i = /** @type {HTMLElement} */ (el);
    i.style.background = i.dataset.bg || "";
    i.style.color = i.dataset.ink || "";
  });
}

/**
 * The list under the charts: one row per event in time order, a button that selects it, and its
 * review (review.js: editable for a reviewer, read-only for anyone else).
 * @param {Event[]} events @param {number | null} selectedId @param {boolean} editable
 */
export function eventListHtml(events, selectedId, editable) {
  if (!events.length) return `<p class="muted">No shocks, drops or tilts were detected in this recording.</p>`;
  const rows = [...events]
    .sort((a, b) => (a.t_recording_s ?? a.t_s) - (b.t_recording_s ?? b.t_s))
    .map((ev) => {
      const k = kindStyle(ev), s = severityStyle(ev);
      const span = eventSpan(ev);
      return `<tr class="event-row${ev.id === selectedId ? " selected" : ""}${ev.review?.reviewed ? " reviewed" : ""}" data-event-id="${ev.id}" data-kind="${esc(ev.kind)}" data-severity="${esc(ev.severity)}">
        <td><button type="button" class="event-go" data-event-id="${ev.id}" title="Go there: cursor, charts and the 3D replay"><i class="sev" data-bg="${esc(s.color)}" data-ink="${esc(s.ink)}">${esc(k.letter)}</i> ${esc(k.text)}</button></td>
        <td class="mono">${span ? esc(num(span.key, 1)) + " s" : "–"}</td>
        <td>${esc(ev.severity)}</td>
        <td>${esc(ev.label || "")}</td>
        <td>${esc(ev.struck_face || ev.side_up || "")}</td>
        <td class="muted">${esc(eventFigures(ev))}</td>
        <td class="review">${reviewHtml(ev, editable)}</td></tr>`;
    })
    .join("");
  return `<table class="events-table"><thead><tr><th>kind</th><th>time</th><th>severity</th><th>figure</th><th>face / side up</th><th>figures</th><th>review</th></tr></thead><tbody>${rows}</tbody></table>`;
}
