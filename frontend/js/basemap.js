// The trip map's offline basemap in levels of detail (issue 14 section 4, "usable in under 1 s"):
// Natural Earth at 1:110m for the world at low zoom (8,000 points), and at 1:50m (80,000
// points) from FINE_ZOOM on, cut to the view and its surroundings, so the map projects and
// draws only what can be seen. Both scales come from the same maintained package (world-atlas,
// vendored by frontend/vendor/basemap/vendor.py), generalised by Natural Earth for those scales.
// The 1:50m level is cut at build time into 15-degree tiles (vendor/basemap/cut_tiles.mjs), so a
// view reads only the tiles around it. The files are fetched, parsed and cut in a Web Worker
// (js/basemap_worker.js): the page's main thread receives only the view's part.

/**
 * @typedef {import("./basemap_cut.js").Box} Box
 * @typedef {import("./basemap_cut.js").Cut} Cut
 */

export { within } from "./basemap_cut.js";

/** From this zoom on the 1:50m level is drawn (about 1:35M at 1280 px: Natural Earth's 1:110m
 * shows its corners there); below it the 1:110m world. */
export const FINE_ZOOM = 4;
/** The 1:50m level is cut to the view grown by this fraction on each side, so a pan within it
 * draws nothing new. */
export const VIEW_PAD = 0.5;
/** Below FINE_ZOOM the map labels only places of this many inhabitants (js/tripmap.js drawPlaces). */
export const COARSE_MIN_POPULATION = 3e6;

/** @type {Worker | null} one per page, kept: it holds the levels it has read */
let worker = null;
let nextId = 0;
/** @type {Map<number, {resolve: (cut: Cut) => void, reject: (err: Error) => void}>} */
const waiting = new Map();

function basemapWorker() {
  if (!worker) {
    worker = new Worker(new URL("./basemap_worker.js", import.meta.url), { type: "module", name: "mrec basemap" });
    worker.addEventListener("message", (e) => {
      const job = waiting.get(e.data.id);
      if (!job) return;
      waiting.delete(e.data.id);
      if (e.data.error) job.reject(new Error(`basemap: ${e.data.error}`));
      else job.resolve(e.data.cut);
    });
    worker.addEventListener("error", (e) => {
      // the worker's script failed to load or threw outside a request: every request fails, and the next starts a new worker
      for (const job of waiting.values()) job.reject(new Error(`basemap worker: ${e.message || "it did not start"}`));
      waiting.clear();
      worker = null;
    });
  }
  return worker;
}

/** Start the worker (its modules load beside the trip's query), before any level is asked for. */
export function startBasemap() {
  basemapWorker();
}

/**
 * A level cut to `box` (the whole level without one) with the places to label there, from the
 * worker. @param {"coarse" | "fine"} level @param {Box | null} box @returns {Promise<Cut>}
 */
export function basemapIn(level, box) {
  const id = ++nextId;
  return new Promise((resolve, reject) => {
    waiting.set(id, { resolve, reject });
    basemapWorker().postMessage({ id, level, box, minPopulation: level === "coarse" ? COARSE_MIN_POPULATION : 0 });
  });
}

/**
 * The box the fine level is cut to for a map view: the view grown by VIEW_PAD on each side.
 * @param {any} bounds an L.LatLngBounds @returns {Box}
 */
export const cutBox = (bounds) => boxOfBounds(bounds.pad(VIEW_PAD));

/** A map view's bounds as a Box. @param {any} b an L.LatLngBounds @returns {Box} */
export const boxOfBounds = (b) => ({ west: b.getWest(), south: Math.max(-90, b.getSouth()), east: b.getEast(), north: Math.min(90, b.getNorth()) });
