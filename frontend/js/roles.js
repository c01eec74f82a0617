// What the signed-in user's roles let them use, so that pages show only the controls they may
// use (docs/security.md). The server decides per fleet; this hides what no fleet of theirs allows.

import { store } from "./store.js";

const RANK = { viewer: 0, operator: 1, admin: 2 };

/**
 * Is the user at least `role` in some fleet? An API token or the service is trusted by the
 * server to say no where needed; a share link's reader is never more than a viewer.
 * @param {"viewer" | "operator" | "admin"} role
 */
export function hasRole(role) {
  const me = store.get().user;
  if (!me || me.kind === "share" || me.kind === "anonymous") return false;
  if (me.kind !== "user") return true;
  return me.fleets.some((f) => RANK[/** @type {keyof RANK} */ (f.role)] >= RANK[role]);
}
