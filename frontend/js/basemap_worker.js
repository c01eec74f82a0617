// The trip map's basemap off the page's main thread (issue 14 section 4, "usable in under 1 s"):
// this module Worker (served from our own origin like every script, so the CSP's 'self' allows
// it) fetches and parses the vendored Natural Earth levels, keeps what it read, and answers each
// request with the level cut to a view (js/basemap_cut.js). The fine level (1:50m) comes in
// tiles cut at build time (vendor/basemap/cut_tiles.mjs): a view reads only the tiles it
// overlaps, a few hundred kB, not the whole world's 756 kB of TopoJSON and 461 kB of places.
//
// Request: {id, level: "coarse" | "fine", box: Box | null, minPopulation}. Answer: {id, cut} or
// {id, error}.

import { boxOf, cutLevel, readLevel, tilesIn } from "./basemap_cut.js";

const BASEMAP = "../vendor/basemap/";

/** @type {Map<string, Promise<any>>} what was read, once per worker (a failed read is tried again) */
const read = new Map();

/** A vendored file parsed and turned by `make`, once. @param {string} file @param {(json: any) => any} make */
function load(file, make) {
  if (!read.has(file)) {
    const url = new URL(BASEMAP + file, import.meta.url);
    const p = fetch(url)
      .then((r) => {
        if (!r.ok) throw new Error(`${url}: ${r.status} ${r.statusText}`);
        return r.json();
      })
      .then(make);
    p.catch(() => read.delete(file));
    read.set(file, p);
  }
  return read.get(file);
}

/** @param {[number, number][]} points */
const line = (points) => ({ points, box: boxOf(points) });

/** A tile of the fine level: its parts with their bounding boxes, and its places. */
const tile = (json) => ({
  land: json.land.map((rings) => ({ rings, box: boxOf(rings[0]) })),
  coast: json.coast.map(line),
  borders: json.borders.map(line),
  places: json.places,
});

/** The fine level's tiles around `box`, cut to it. @param {import("./basemap_cut.js").Box} box */
async function fineIn(box) {
  const index = await load("cut/index.json", (json) => json);
  const tiles = await Promise.all(tilesIn(index, box).map((name) => load(`cut/${name}.json`, tile)));
  const level = { level: "fine", land: [], coast: [], borders: [], points: 0 };
  const places = [];
  for (const t of tiles) {
    level.land.push(...t.land);
    level.coast.push(...t.coast);
    level.borders.push(...t.borders);
    places.push(...t.places);
  }
  places.sort((a, b) => b[2] - a[2]); // largest first, as the map labels them
  return cutLevel(level, box, places);
}

/** The coarse level (1:110m), the whole world, with the world's places of `minPopulation` or more
 * (cut/places-coarse.json holds those of COARSE_MIN_POPULATION or more, all the coarse map labels). */
async function coarseIn(box, minPopulation) {
  const [lv, places] = await Promise.all([
    load("countries-110m.json", (json) => readLevel(json, "coarse")),
    load("cut/places-coarse.json", (json) => json),
  ]);
  return cutLevel(lv, box, places, minPopulation);
}

self.addEventListener("message", async (/** @type {MessageEvent} */ e) => {
  const { id, level, box, minPopulation } = e.data;
  try {
    if (level === "fine" && !box) throw new Error("the fine level is cut to a view: a box is needed");
    const cut = level === "fine" ? await fineIn(box) : await coarseIn(box, minPopulation);
    self.postMessage({ id, cut });
  } catch (err) {
    self.postMessage({ id, error: String(err?.message ?? err) });
  }
});
