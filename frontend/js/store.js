// One observable state for what several views share: who is signed in, the fleet, and the live
// sessions. A view reads `store.get()`, changes a slice with `store.set(slice, patch)` and
// hears changes with `store.subscribe(slice, fn)` (the returned function unsubscribes; call it in
// the view's dispose). Small on purpose: no reducers, no framework; a slice is replaced, never
// mutated, so a subscriber can compare the old and the new value.

/**
 * @typedef {import("./contract.js").Board} Board
 * @typedef {import("./contract.js").Recording} Recording
 * @typedef {import("./contract.js").LiveStatus} LiveStatus
 * @typedef {import("./contract.js").Me} Me
 *
 * @typedef {object} AppState
 * @property {Me | null} user  who is signed in (GET /api/session), set by the shell before any view
 * @property {{boards: Board[], recordings: Recording[], changed: number}} fleet
 *   `changed` counts changes made elsewhere (an upload finished): the fleet view reloads
 * @property {{sessions: Record<string, LiveStatus>, server: boolean, records: Record<number, number>}} live
 *   `records`: recording id -> records stored, kept after a stream stops
 */

/**
 * @template {object} S
 * @param {S} initial
 */
export function createStore(initial) {
  let state = initial;
  /** @type {Set<{slice: keyof S, fn: (value: any, old: any) => void}>} */
  const subs = new Set();
  return {
    /** @returns {S} */
    get: () => state,
    /**
     * Merge `patch` into one slice and tell that slice's subscribers.
     * @template {keyof S} K
     * @param {K} slice
     * @param {Partial<S[K]>} patch
     */
    set(slice, patch) {
      const old = state[slice];
      const next = /** @type {S[K]} */ (Object.assign({}, old, patch));
      state = /** @type {S} */ (Object.assign({}, state, { [slice]: next }));
      for (const s of [...subs]) if (s.slice === slice) s.fn(next, old);
    },
    /**
     * @template {keyof S} K
     * @param {K} slice
     * @param {(value: S[K], old: S[K]) => void} fn
     * @returns {() => void} unsubscribe
     */
    subscribe(slice, fn) {
      const entry = { slice, fn };
      subs.add(entry);
      return () => subs.delete(entry);
    },
  };
}

/** @type {AppState} */
const INITIAL = {
  user: null,
  fleet: { boards: [], recordings: [], changed: 0 },
  live: { sessions: {}, server: false, records: {} },
};

/** The dashboard's one store. */
export const store = createStore(INITIAL);
