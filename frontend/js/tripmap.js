// The trip's map: every segment's track on one map (the paper's Fig 5 over the whole trip),
// legs coloured and dashed by mode, stops and events as markers by kind and severity, over an
// offline basemap (Natural Earth land, coastlines and borders, GeoNames places; vendored, see
// docs/frontend.md). A tile source is drawn only where the user configured one (tileSetting).
//
// Leaflet draws on change only (no animation loop while idle): the basemap's polygons go to a
// canvas renderer (many vertices, one element), the trip's lines and markers to SVG, so tests
// and people can find them in the DOM.

import * as L from "../vendor/leaflet/leaflet-src.esm.js";
import { esc } from "./format.js";

/** Leg modes (transport.motion.MODES): colour, SVG dash pattern and the label in the legend. */
export const MODES = {
  rest: { color: "#7d8696", dash: "2 6", label: "at rest", short: "rest", letter: "·" },
  handled: { color: "#8e44ad", dash: "1 5", label: "handled (carried)", short: "carried", letter: "H" },
  lifted: { color: "#d35400", dash: "10 4 2 4", label: "forklift / lifted", short: "lifted", letter: "L" },
  road: { color: "#2f6fde", dash: "", label: "road vehicle", short: "road", letter: "R" },
  ship: { color: "#138d75", dash: "12 6", label: "ship", short: "ship", letter: "S" },
  air: { color: "#c0392b", dash: "4 4", label: "aircraft", short: "air", letter: "A" },
};
const OTHER_MODE = { color: "#555", dash: "3 3", label: "other", short: "other", letter: "?" };
/** @param {string} mode */
export const modeStyle = (mode) => MODES[mode] || { ...OTHER_MODE, label: String(mode), short: String(mode) };

/** Severity for the dump's profile: high fails it. */
export const SEVERITIES = {
  high: { color: "#c62828", label: "high (fails the profile)" },
  medium: { color: "#e08a00", label: "medium" },
  low: { color: "#2f6fde", label: "low" },
};
export const severityStyle = (s) => SEVERITIES[s] || { color: "#7d8696", label: String(s) };

/** Event kinds: the letter in the marker (not by colour alone) and the word. */
export const KINDS = {
  shock: { letter: "S", label: "shock" },
  drop: { letter: "D", label: "drop" },
  tilt: { letter: "T", label: "tilt" },
};
export const kindStyle = (k) => KINDS[k] || { letter: "?", label: String(k) };

const WATER = "#cfe3f3";
const LAND = "#f4f1e8";
const COAST = "#8fb3cf";
const BORDER = "#a79f91";

/** Where the user's tile source is kept (this browser only); nothing is fetched without one. */
export const TILE_SETTING_KEY = "mrec.map.tiles";

/** @returns {{url: string, attribution: string} | null} */
export function tileSetting() {
  try {
    const v = JSON.parse(localStorage.getItem(TILE_SETTING_KEY) || "null");
    return v && typeof v.url === "string" && v.url ? { url: v.url, attribution: String(v.attribution || "") } : null;
  } catch (_) {
    return null;
  }
}

/** @param {{url: string, attribution?: string} | null} value */
export function saveTileSetting(value) {
  if (value && value.url) localStorage.setItem(TILE_SETTING_KEY, JSON.stringify(value));
  else localStorage.removeItem(TILE_SETTING_KEY);
}

const POINTS_PER_SLICE = 4000; // the basemap's points projected per task (a few ms on a quiet core)

/**
 * A multi-part feature (or bare geometry, as topojson's mesh gives) as one feature per part (a
 * polygon, a line), so it can be drawn in slices. @param {any} g
 */
function featureParts(g) {
  const f = g.type === "Feature" ? g : { type: "Feature", properties: {}, geometry: g };
  const single = { MultiPolygon: "Polygon", MultiLineString: "LineString" }[f.geometry?.type];
  if (!single) return [f];
  return f.geometry.coordinates.map((c) => ({ type: "Feature", properties: f.properties || {}, geometry: { type: single, coordinates: c } }));
}

/** How many positions a GeoJSON coordinates array holds. @param {any[]} c @returns {number} */
const pointCount = (c) => (Array.isArray(c[0]) ? c.reduce((n, x) => n + pointCount(x), 0) : 1);

/** Resolves once the browser has painted the page as it is now (the next frame, then a task). */
export const afterPaint = () => new Promise((resolve) => requestAnimationFrame(() => setTimeout(resolve, 0)));

/** @type {Promise<{land: any, borders: any, places: any[]}> | null} */
let basemapOnce = null;

/** The vendored basemap, fetched once per page from this server (start it early: it is 1.2 MB). */
export function loadBasemap() {
  if (!basemapOnce) {
    const json = (url) =>
      fetch(url).then((r) => {
        if (!r.ok) throw new Error(`${url}: ${r.status} ${r.statusText}`);
        return r.json();
      });
    basemapOnce = Promise.all([
      // beside this module, so under its release path (cached for good: backend/api/static.py)
      json(new URL("../vendor/basemap/countries-50m.json", import.meta.url)),
      json(new URL("../vendor/basemap/places.json", import.meta.url)),
      import("../vendor/topojson-client/index.js"),
    ]).then(([topo, places, { feature, mesh }]) => ({
      land: feature(topo, topo.objects.land),
      borders: mesh(topo, topo.objects.countries, (a, b) => a !== b),
      places,
    }));
    basemapOnce.catch(() => (basemapOnce = null));
  }
  return basemapOnce;
}

/**
 * @typedef {{mode: string, label: string, points: [number, number][]}} MapLeg  points [lat, lon]
 * @typedef {{id: string, lat: number, lon: number, title: string}} MapStop
 * @typedef {{id: number, kind: string, severity: string, lat: number, lon: number, title: string}} MapEvent
 */

export class TripMap {
  /**
   * @param {HTMLElement} host
   * @param {{onSelectEvent?: (id: number) => void}} [opts]
   */
  constructor(host, opts = {}) {
    this.host = host;
    this.onSelectEvent = opts.onSelectEvent || (() => {});
    this.map = L.map(host, { zoomControl: true, attributionControl: true, worldCopyJump: true, preferCanvas: false });
    this.map.getContainer().style.background = WATER;
    this.map.setView([20, 0], 2);
    this.baseRenderer = L.canvas({ padding: 0.2 });
    this.overlay = L.featureGroup().addTo(this.map);
    this.placeLayer = L.layerGroup().addTo(this.map);
    /** @type {Map<number, any>} */
    this.eventMarkers = new Map();
    this.selected = null;
    this.basemap = null;
    this.tiles = null;
    this.disposed = false;
    this._onView = () => this.drawPlaces();
    this.map.on("moveend", this._onView);
    this.addLegend();
  }

  /**
   * Draw the basemap (built-in, and the configured tile source above it if there is one), after
   * the page as it is now has been painted, and a slice at a time: projecting the land's 60,000
   * points was the page's longest task, and a click on the table or the map waited for it. The
   * trip, the table and the verdict come first; between slices the page answers (issue 14 section 4).
   */
  async drawBasemap() {
    const data = await loadBasemap();
    await afterPaint();
    if (this.disposed) return;
    const common = { renderer: this.baseRenderer, interactive: false };
    // the land's outline is the coastline: one layer, not a second copy of its 60,000 points
    const land = L.geoJSON(null, { ...common, style: { color: COAST, weight: 1, fill: true, fillColor: LAND, fillOpacity: 1 } }).addTo(this.map);
    const borders = L.geoJSON(null, { ...common, style: { color: BORDER, weight: 0.8, dashArray: "4 3", fill: false } }).addTo(this.map);
    if (!(await this.addInSlices(land, data.land)) || !(await this.addInSlices(borders, data.borders))) return;
    this.basemap = { land, borders, places: data.places };
    this.map.attributionControl.setPrefix("Leaflet");
    this.map.attributionControl.addAttribution("Natural Earth (world-atlas) · places: GeoNames");
    const tiles = tileSetting();
    if (tiles) this.tiles = L.tileLayer(tiles.url, { attribution: esc(tiles.attribution), maxZoom: 19 }).addTo(this.map);
    this.overlay.bringToFront?.();
    this.drawPlaces();
    performance.mark("mrec:trip-basemap-drawn"); // benchmarks/trip_page.py reads it
  }

  /**
   * Add a GeoJSON feature's parts to `group` about POINTS_PER_SLICE points per task, giving the
   * page back between slices. False: the map was disposed meanwhile.
   * @param {any} group an L.GeoJSON on the map @param {any} geojson a Feature or FeatureCollection
   */
  async addInSlices(group, geojson) {
    let points = 0;
    for (const part of (geojson.type === "FeatureCollection" ? geojson.features : [geojson]).flatMap(featureParts)) {
      group.addData(part);
      points += pointCount(part.geometry.coordinates);
      if (points >= POINTS_PER_SLICE) {
        points = 0;
        await new Promise((resolve) => setTimeout(resolve, 0));
        if (this.disposed) return false;
      }
    }
    return true;
  }

  /** Label the largest places in view that do not overlap (about one per 150 x 24 px). */
  drawPlaces() {
    this.placeLayer.clearLayers();
    if (!this.basemap || this.tiles) return; // a tile source has its own names
    const bounds = this.map.getBounds().pad(0.05);
    const zoom = this.map.getZoom();
    const minPop = zoom <= 3 ? 3e6 : zoom <= 5 ? 5e5 : zoom <= 7 ? 1.5e5 : 0;
    const taken = new Set();
    let n = 0;
    for (const [lon, lat, pop, name] of this.basemap.places) {
      if (pop < minPop) break; // largest first
      if (!bounds.contains([lat, lon])) continue;
      const p = this.map.latLngToContainerPoint([lat, lon]);
      const cell = `${Math.floor(p.x / 150)}:${Math.floor(p.y / 24)}`;
      if (taken.has(cell)) continue;
      taken.add(cell);
      L.marker([lat, lon], {
        interactive: false,
        keyboard: false,
        icon: L.divIcon({ className: "map-place", html: `<span>${esc(name)}</span>`, iconSize: null }),
      }).addTo(this.placeLayer);
      if (++n >= 40) break;
    }
  }

  addLegend() {
    const legend = L.control({ position: "bottomleft" });
    legend.onAdd = () => {
      const div = L.DomUtil.create("div", "map-legend");
      div.dataset.testid = "map-legend";
      L.DomEvent.disableClickPropagation(div);
      this.legendEl = div;
      return div;
    };
    legend.addTo(this.map);
  }

  /** @param {string[]} modes the modes the trip has */
  renderLegend(modes) {
    const line = (m) => {
      const s = modeStyle(m);
      return `<div class="row" data-mode="${esc(m)}"><svg width="34" height="10" aria-hidden="true"><line x1="1" y1="5" x2="33" y2="5" stroke="${s.color}" stroke-width="4" stroke-dasharray="${s.dash}"/></svg>${esc(s.label)}</div>`;
    };
    const marks = Object.entries(KINDS)
      .map(([k, s]) => `<span class="ev-mark sev-none">${s.letter}</span> ${s.label}`)
      .join(" ");
    const sev = Object.entries(SEVERITIES)
      .map(([name, s]) => `<span class="sev-dot sev-${esc(name)}"></span>${esc(s.label.split(" ")[0])}`)
      .join(" ");
    this.legendEl.innerHTML = `${modes.map(line).join("")}<div class="row"><span class="stop-mark">P</span> stop</div>
      <div class="row">${marks}</div><div class="row">${sev}</div>`;
  }

  /**
   * @param {{legs: MapLeg[], stops: MapStop[], events: MapEvent[]}} trip
   */
  setTrip({ legs, stops, events }) {
    this.overlay.clearLayers();
    this.eventMarkers.clear();
    for (const leg of legs) {
      if (leg.points.length < 2) continue;
      const s = modeStyle(leg.mode);
      // A white casing under the line keeps a dashed leg readable on the basemap.
      L.polyline(leg.points, { color: "#fff", weight: 7, opacity: 0.8, interactive: false }).addTo(this.overlay);
      L.polyline(leg.points, { color: s.color, weight: 4, dashArray: s.dash || null, className: `trip-leg mode-${leg.mode}` })
        .bindTooltip(leg.label, { sticky: true })
        .addTo(this.overlay);
    }
    for (const stop of stops) {
      L.marker([stop.lat, stop.lon], {
        title: stop.title,
        icon: L.divIcon({ className: "map-stop", html: `<span class="stop-mark">P</span>`, iconSize: [18, 18] }),
        zIndexOffset: -500, // under the events: a stop and an event often share a place
      })
        .bindTooltip(stop.title)
        .addTo(this.overlay);
    }
    // Events at (nearly) one place sit side by side in a row centred on it, so each can be clicked.
    const key = (ev) => `${ev.lat.toFixed(4)}:${ev.lon.toFixed(4)}`;
    const groups = new Map();
    for (const ev of events) groups.set(key(ev), (groups.get(key(ev)) || 0) + 1);
    const placed = new Map();
    for (const ev of events) {
      const k = kindStyle(ev.kind);
      const n = groups.get(key(ev));
      const i = placed.get(key(ev)) || 0;
      placed.set(key(ev), i + 1);
      const m = L.marker([ev.lat, ev.lon], {
        title: ev.title,
        zIndexOffset: 500,
        riseOnHover: true,
        icon: L.divIcon({
          className: "map-event",
          html: `<span class="ev-mark sev-${esc(ev.severity)}" data-event="${ev.id}">${k.letter}</span>`,
          iconSize: [20, 20],
          iconAnchor: [10 + ((n - 1) / 2 - i) * 22, 10],
        }),
      })
        .bindTooltip(ev.title)
        .on("click", () => this.onSelectEvent(ev.id))
        .addTo(this.overlay);
      this.eventMarkers.set(ev.id, m);
    }
    this.renderLegend([...new Set(legs.map((l) => l.mode))]);
    const b = this.overlay.getBounds();
    if (b.isValid()) this.map.fitBounds(b, { padding: [24, 24], maxZoom: 16 });
  }

  /** Highlight one event's marker and bring it into view. @param {number | null} id */
  select(id) {
    const before = this.selected != null ? this.eventMarkers.get(this.selected) : null;
    before?.getElement()?.classList.remove("selected");
    before?.setZIndexOffset(500);
    this.selected = id;
    const m = id != null ? this.eventMarkers.get(id) : null;
    if (!m) return;
    m.getElement()?.classList.add("selected");
    m.setZIndexOffset(1000);
    if (!this.map.getBounds().pad(-0.1).contains(m.getLatLng())) this.map.panTo(m.getLatLng());
  }

  invalidateSize() {
    this.map.invalidateSize();
  }

  dispose() {
    this.disposed = true;
    this.map.off("moveend", this._onView);
    this.map.remove();
  }
}
