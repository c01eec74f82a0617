// The trip map's offline basemap in levels of detail (issue 14 section 4, "usable in under 1 s"):
// Natural Earth at 1:110m for the world at low zoom (8,000 points), and at 1:50m (80,000
// points) from FINE_ZOOM on, cut to the view and its surroundings, so the map projects and
// draws only what can be seen. Both scales come from the same maintained package (world-atlas,
// vendored by frontend/vendor/basemap/vendor.py), generalised by Natural Earth for those scales;
// the cut uses Leaflet's own polygon clipping (PolyUtil.clipPolygon, Sutherland-Hodgman).

import * as L from "../vendor/leaflet/leaflet-src.esm.js";

/** From this zoom on the 1:50m level is drawn (about 1:35M at 1280 px: Natural Earth's 1:110m
 * shows its corners there); below it the 1:110m world. */
export const FINE_ZOOM = 4;
/** The 1:50m level is cut to the view grown by this fraction on each side, so a pan within it
 * draws nothing new. */
export const VIEW_PAD = 0.5;

const FILES = { coarse: "countries-110m.json", fine: "countries-50m.json" };

/**
 * @typedef {[number, number][]} Ring  [lon_deg, lat_deg] points
 * @typedef {{west: number, south: number, east: number, north: number}} Box  degrees
 * @typedef {{rings: Ring[], box: Box}} LandPart  a polygon: its outer ring, then its holes
 * @typedef {{points: Ring, box: Box}} BorderPart  a line
 * @typedef {{level: string, land: LandPart[], borders: BorderPart[], points: number}} Level
 */

/** @type {Record<string, Promise<any>>} */
const fetched = {};
/** @type {Record<string, Promise<Level>>} */
const levels = {};

/** A vendored file, fetched once per page (beside this module, under its release path). @param {string} name */
function fetchJson(name) {
  if (!fetched[name]) {
    const url = new URL(`../vendor/basemap/${name}`, import.meta.url);
    fetched[name] = fetch(url).then((r) => {
      if (!r.ok) throw new Error(`${url}: ${r.status} ${r.statusText}`);
      return r.json();
    });
    fetched[name].catch(() => delete fetched[name]);
  }
  return fetched[name];
}

/** Start fetching what the first view needs (the coarse world, the places) without parsing it. */
export function prefetchBasemap() {
  fetchJson(FILES.coarse).catch(() => {});
  fetchJson("places.json").catch(() => {});
}

/** The populated places, largest first: [lon_deg, lat_deg, population, name, country]. @returns {Promise<any[]>} */
export const loadPlaces = () => fetchJson("places.json");

/** @param {Ring} pts @returns {Box} */
function boxOf(pts) {
  let west = Infinity, south = Infinity, east = -Infinity, north = -Infinity;
  for (const [x, y] of pts) {
    if (x < west) west = x;
    if (x > east) east = x;
    if (y < south) south = y;
    if (y > north) north = y;
  }
  return { west, south, east, north };
}

/** @param {Box} a @param {Box} b */
const overlaps = (a, b) => a.west <= b.east && a.east >= b.west && a.south <= b.north && a.north >= b.south;
/** @param {Box} inner @param {Box} outer */
export const within = (inner, outer) =>
  inner.west >= outer.west && inner.east <= outer.east && inner.south >= outer.south && inner.north <= outer.north;

/**
 * One level: land as polygons and borders (the arcs two countries share) as lines, each with its
 * bounding box, parsed from the TopoJSON once per page.
 * @param {"coarse" | "fine"} level @returns {Promise<Level>}
 */
export function loadLevel(level) {
  if (!levels[level]) {
    levels[level] = Promise.all([fetchJson(FILES[level]), import("../vendor/topojson-client/index.js")]).then(
      ([topo, { feature, mesh }]) => {
        const polygons = (g) => (g.type === "Polygon" ? [g.coordinates] : g.type === "MultiPolygon" ? g.coordinates : []);
        const lines = (g) => (g.type === "LineString" ? [g.coordinates] : g.type === "MultiLineString" ? g.coordinates : []);
        const landGeo = feature(topo, topo.objects.land);
        const geoms = landGeo.type === "FeatureCollection" ? landGeo.features.map((f) => f.geometry) : [landGeo.geometry];
        const land = geoms.flatMap(polygons).map((rings) => ({ rings, box: boxOf(rings[0]) }));
        const borders = lines(mesh(topo, topo.objects.countries, (a, b) => a !== b)).map((points) => ({ points, box: boxOf(points) }));
        const points = land.reduce((n, p) => n + p.rings.reduce((m, r) => m + r.length, 0), 0) + borders.reduce((n, b) => n + b.points.length, 0);
        return { level, land, borders, points };
      },
    );
    levels[level].catch(() => delete levels[level]);
  }
  return levels[level];
}

/**
 * A polygon cut to `box` (Leaflet's Sutherland-Hodgman clipping on [lon, lat] as x, y): the
 * whole polygon when it lies inside, null when it misses the box.
 * @param {LandPart} part @param {Box} box @returns {Ring[] | null}
 */
function cutPolygon(part, box) {
  if (!overlaps(part.box, box)) return null;
  if (within(part.box, box)) return part.rings;
  const bounds = L.bounds([box.west, box.south], [box.east, box.north]);
  /** @param {Ring} ring @returns {Ring} */
  const clip = (ring) => L.PolyUtil.clipPolygon(ring.map(([x, y]) => L.point(x, y)), bounds, false).map((p) => [p.x, p.y]);
  const [outer, ...holes] = part.rings;
  const cut = clip(outer);
  if (cut.length < 3) return null; // the outline misses the box (only its bounding box met it)
  return [cut, ...holes.map(clip).filter((ring) => ring.length >= 3)];
}

/**
 * A line cut to `box`: the runs of its points in the box, each with its neighbours outside so
 * the line still reaches the box's edge. @param {BorderPart} part @param {Box} box @returns {Ring[]}
 */
function cutLine(part, box) {
  if (!overlaps(part.box, box)) return [];
  if (within(part.box, box)) return [part.points];
  const pts = part.points;
  const inside = pts.map(([x, y]) => x >= box.west && x <= box.east && y >= box.south && y <= box.north);
  /** @type {Ring[]} */
  const runs = [];
  /** @type {Ring} */
  let run = [];
  for (let i = 0; i < pts.length; i++) {
    if (inside[i] || inside[i - 1] || inside[i + 1]) run.push(pts[i]);
    else if (run.length) {
      if (run.length >= 2) runs.push(run);
      run = [];
    }
  }
  if (run.length >= 2) runs.push(run);
  return runs;
}

/**
 * The level's GeoJSON features within `box` (all of them without one): land polygons and border
 * lines, as one feature per part so the map can add them a slice at a time.
 * @param {Level} lv @param {Box | null} box
 * @returns {{land: any[], borders: any[], points: number}}
 */
export function featuresIn(lv, box) {
  const poly = (rings) => ({ type: "Feature", properties: {}, geometry: { type: "Polygon", coordinates: rings } });
  const line = (pts) => ({ type: "Feature", properties: {}, geometry: { type: "LineString", coordinates: pts } });
  const land = [];
  const borders = [];
  let points = 0;
  for (const part of lv.land) {
    const rings = box ? cutPolygon(part, box) : part.rings;
    if (!rings) continue;
    land.push(poly(rings));
    points += rings.reduce((n, r) => n + r.length, 0);
  }
  for (const part of lv.borders) {
    for (const pts of box ? cutLine(part, box) : [part.points]) {
      borders.push(line(pts));
      points += pts.length;
    }
  }
  return { land, borders, points };
}

/**
 * The box the fine level is cut to for a map view: the view grown by VIEW_PAD on each side.
 * @param {any} bounds an L.LatLngBounds @returns {Box}
 */
export const cutBox = (bounds) => boxOfBounds(bounds.pad(VIEW_PAD));

/** A map view's bounds as a Box. @param {any} b an L.LatLngBounds @returns {Box} */
export const boxOfBounds = (b) => ({ west: b.getWest(), south: Math.max(-90, b.getSouth()), east: b.getEast(), north: Math.min(90, b.getNorth()) });
