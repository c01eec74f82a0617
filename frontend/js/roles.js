// What the signed-in user may do, so that pages show only the controls they may use
// (docs/security.md). The server decides per fleet, and the pages decide the same way: every
// board, dump, recording, trip and live session says its `fleet_id`, and /api/session says, for
// each fleet one is a member of, the actions one's role allows there (`Me.fleets[].actions`,
// from backend/permissions.py), so no page keeps its own copy of the role table.

import { store } from "./store.js";

/** @typedef {import("./contract.js").Me} Me */

/** The command line, a worker or the service: trusted by the server with everything. */
const TRUSTED = new Set(["cli", "system", "worker"]);

/** @param {Me | null | undefined} me */
function fleetsOf(me) {
  if (!me || me.kind === "share" || me.kind === "anonymous") return [];
  return me.fleets;
}

/**
 * May the signed-in user do `action` (e.g. "board.edit") to something of fleet `fleetId`? A
 * share link's reader changes nothing; an unknown fleet (null) allows nothing.
 * @param {string} action @param {number | null | undefined} fleetId
 */
export function may(action, fleetId) {
  const me = store.get().user;
  if (me && TRUSTED.has(me.kind)) return true;
  if (fleetId == null) return false;
  return fleetsOf(me).some((f) => f.id === fleetId && f.actions.includes(action));
}

/**
 * May the signed-in user do `action` in some fleet? For what has no fleet yet: an upload (the
 * board of the file decides, the server answers), connecting a port whose board is not known.
 * @param {string} action
 */
export function mayAnywhere(action) {
  const me = store.get().user;
  if (me && TRUSTED.has(me.kind)) return true;
  return fleetsOf(me).some((f) => f.actions.includes(action));
}
