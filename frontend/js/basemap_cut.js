// The offline basemap's levels read and cut to a view, as pure functions without the DOM, so the
// basemap's Web Worker (js/basemap_worker.js) runs them off the page's main thread. A level is
// Natural Earth's land (polygons) and borders (the arcs two countries share) from world-atlas's
// TopoJSON (topojson-client); the cut is lineclip's (Sutherland-Hodgman for polygons,
// Cohen-Sutherland for lines).

import { feature, mesh } from "../vendor/topojson-client/index.js";
import { clipPolygon, clipPolyline } from "../vendor/lineclip/index.js";

/**
 * @typedef {[number, number][]} Ring  [lon_deg, lat_deg] points
 * @typedef {{west: number, south: number, east: number, north: number}} Box  degrees
 * @typedef {{rings: Ring[], box: Box}} LandPart  a polygon: its outer ring, then its holes
 * @typedef {{points: Ring, box: Box}} BorderPart  a line
 * @typedef {{level: string, land: LandPart[], coast?: BorderPart[], borders: BorderPart[], points: number}} Level
 *   coast: the coastline as lines where the land was cut into tiles (a tile's edge is no coast);
 *   without it the land's outline is the coast
 * @typedef {[number, number, number, string, string]} Place  [lon_deg, lat_deg, population, name, country]
 * @typedef {{level: string, box: Box | null, land: Ring[][], coast: Ring[] | null, borders: Ring[], places: Place[], points: number}} Cut
 * @typedef {{tile_deg: number, tiles: Record<string, number>}} TileIndex  tile "<west>_<south>" -> its points
 */

/**
 * A line's bounding box. An indexed loop: destructuring each point (`for (const [x, y] of pts)`)
 * made this the page's largest JavaScript cost over the 1:50m level's 80,617 points (the profile
 * in docs/benchmarks/frontend.md). @param {Ring} pts @returns {Box}
 */
export function boxOf(pts) {
  let west = Infinity, south = Infinity, east = -Infinity, north = -Infinity;
  for (let i = 0; i < pts.length; i++) {
    const x = pts[i][0], y = pts[i][1];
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
 * A level from its TopoJSON: land as polygons, borders as lines, each with its bounding box.
 * @param {any} topo @param {string} level @returns {Level}
 */
export function readLevel(topo, level) {
  const polygons = (g) => (g.type === "Polygon" ? [g.coordinates] : g.type === "MultiPolygon" ? g.coordinates : []);
  const lines = (g) => (g.type === "LineString" ? [g.coordinates] : g.type === "MultiLineString" ? g.coordinates : []);
  const landGeo = feature(topo, topo.objects.land);
  const geoms = landGeo.type === "FeatureCollection" ? landGeo.features.map((f) => f.geometry) : [landGeo.geometry];
  const land = geoms.flatMap(polygons).map((rings) => ({ rings, box: boxOf(rings[0]) }));
  const borders = lines(mesh(topo, topo.objects.countries, (a, b) => a !== b)).map((points) => ({ points, box: boxOf(points) }));
  const points = land.reduce((n, p) => n + p.rings.reduce((m, r) => m + r.length, 0), 0) + borders.reduce((n, b) => n + b.points.length, 0);
  return { level, land, borders, points };
}

/** @param {Box} box @returns {[number, number, number, number]} lineclip's [xmin, ymin, xmax, ymax] */
const bboxOf = (box) => [box.west, box.south, box.east, box.north];

/**
 * A polygon cut to `box`: the whole polygon when it lies inside, null when it misses the box.
 * @param {LandPart} part @param {Box} box @returns {Ring[] | null}
 */
export function cutPolygon(part, box) {
  if (!overlaps(part.box, box)) return null;
  if (within(part.box, box)) return part.rings;
  const [outer, ...holes] = part.rings;
  const cut = clipPolygon(outer, bboxOf(box));
  if (cut.length < 3) return null; // the outline misses the box (only its bounding box met it)
  return [cut, ...holes.map((ring) => clipPolygon(ring, bboxOf(box))).filter((ring) => ring.length >= 3)];
}

/** A line cut to `box`: its parts inside, each ending on the box's edge. @param {BorderPart} part @param {Box} box @returns {Ring[]} */
export function cutLine(part, box) {
  if (!overlaps(part.box, box)) return [];
  if (within(part.box, box)) return [part.points];
  return clipPolyline(part.points, bboxOf(box)).filter((run) => run.length >= 2);
}

/**
 * A level's land polygons and border lines within `box` (all of them without one), and the
 * places that the map may label there (largest first): inside the box, or the world's places of
 * at least `minPopulation` without a box.
 * @param {Level} lv @param {Box | null} box @param {Place[]} places @param {number} minPopulation
 * @returns {Cut}
 */
export function cutLevel(lv, box, places, minPopulation = 0) {
  const land = [];
  const borders = [];
  let points = 0;
  for (const part of lv.land) {
    const rings = box ? cutPolygon(part, box) : part.rings;
    if (!rings) continue;
    land.push(rings);
    points += rings.reduce((n, r) => n + r.length, 0);
  }
  const lines = (parts, into) => {
    for (const part of parts) {
      for (const pts of box ? cutLine(part, box) : [part.points]) {
        into.push(pts);
        points += pts.length;
      }
    }
  };
  const coast = lv.coast ? [] : null;
  if (lv.coast) lines(lv.coast, coast);
  lines(lv.borders, borders);
  const inBox = box
    ? places.filter(([lon, lat]) => lon >= box.west && lon <= box.east && lat >= box.south && lat <= box.north)
    : places.filter((p) => p[2] >= minPopulation);
  return { level: lv.level, box, land, coast, borders, places: inBox, points };
}

/**
 * The tiles of a tiled level (vendor/basemap/cut_tiles.mjs) that overlap `box` and hold
 * anything, by name. @param {TileIndex} index @param {Box} box @returns {string[]}
 */
export function tilesIn(index, box) {
  const d = index.tile_deg;
  const names = [];
  for (let west = -180; west < 180; west += d) {
    for (let south = -90; south < 90; south += d) {
      const name = `${west}_${south}`;
      if (name in index.tiles && overlaps({ west, south, east: west + d, north: south + d }, box)) names.push(name);
    }
  }
  return names;
}
