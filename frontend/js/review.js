// An event's review, the same on the trip page's event table and the recording page's event
// list: the "reviewed" box and the note, saved through PUT /api/events/{id}/review (operators and
// admins, action event.review); a viewer (or a share link) sees the mark and the note read-only.
// What the reviewer typed stays in the field when a save fails; only the failure is said.

import { api } from "./api.js";
import { esc, utc } from "./format.js";
import { may } from "./roles.js";

/** @typedef {import("./contract.js").TripEvent} TripEvent */

/** May whoever is signed in review the events of fleet `fleetId`'s trips? (its operators and
 * admins; a viewer there, or a share link, reads the reviews) @param {number} fleetId */
export function canReview(fleetId) {
  return may("event.review", fleetId);
}

/** Who reviewed it and when, in words. @param {TripEvent["review"]} r */
function reviewedBy(r) {
  if (!r.reviewed) return "not reviewed";
  const who = r.reviewed_by ? ` by ${r.reviewed_by.replace(/^user:/, "")}` : "";
  const when = r.reviewed_at ? `, ${utc(Date.parse(r.reviewed_at))}` : "";
  return `reviewed${who}${when}`;
}

/**
 * The review cell of an event's row: the box, the note and Save for a reviewer; the mark and the
 * note as text for anyone else.
 * @param {TripEvent} e @param {boolean} editable
 */
export function reviewHtml(e, editable) {
  const r = e.review;
  if (!editable) {
    return `<span class="review-state${r.reviewed ? " reviewed" : ""}" title="${esc(reviewedBy(r))}">${r.reviewed ? "✓ reviewed" : "not reviewed"}</span>${
      r.note ? ` <span class="review-note">${esc(r.note)}</span>` : ""
    }`;
  }
  return `<label title="Mark as reviewed (${esc(reviewedBy(r))})"><input type="checkbox" name="reviewed" ${r.reviewed ? "checked" : ""}> reviewed</label>
    <input type="text" name="note" maxlength="4000" placeholder="note" value="${esc(r.note)}" aria-label="Note on this event">
    <button type="button" name="save-note">Save</button> <span class="saved muted" role="status"></span>`;
}

/**
 * Save the reviews edited under `host`: a change of the box or a click on Save in a row
 * (`rowSelector`, its event id in `data-{idAttr}`) puts that row's mark and note.
 * @param {HTMLElement} host
 * @param {{rowSelector: string, idOf: (row: HTMLElement) => number, onSaved: (saved: TripEvent) => void}} opts
 */
export function wireReview(host, { rowSelector, idOf, onSaved }) {
  const save = (/** @type {HTMLElement} */ row) => saveReview(row, idOf(row)).then((saved) => saved && onSaved(saved));
  host.addEventListener("change", (e) => {
    const box = /** @type {HTMLElement} */ (e.target).closest("input[name=reviewed]");
    const row = box?.closest(rowSelector);
    if (row) save(/** @type {HTMLElement} */ (row));
  });
  host.addEventListener("click", (e) => {
    const btn = /** @type {HTMLElement} */ (e.target).closest("button[name=save-note]");
    const row = btn?.closest(rowSelector);
    if (row) save(/** @type {HTMLElement} */ (row));
  });
  host.addEventListener("keydown", (e) => {
    const input = /** @type {HTMLElement} */ (e.target).closest("input[name=note]");
    const row = input?.closest(rowSelector);
    if (row && e.key === "Enter") {
      e.preventDefault();
      save(/** @type {HTMLElement} */ (row));
    }
  });
}

/** @param {HTMLElement} row @param {number} id @returns {Promise<TripEvent | null>} */
async function saveReview(row, id) {
  const reviewed = /** @type {HTMLInputElement} */ (row.querySelector("input[name=reviewed]")).checked;
  const note = /** @type {HTMLInputElement} */ (row.querySelector("input[name=note]")).value;
  const status = /** @type {HTMLElement} */ (row.querySelector(".saved"));
  status.textContent = "saving…";
  status.classList.remove("bad");
  try {
    const saved = await api.reviewEvent(id, { reviewed, note });
    status.textContent = "saved";
    return saved;
  } catch (err) {
    status.textContent = `not saved: ${err.message}`;
    status.classList.add("bad");
    return null;
  }
}
