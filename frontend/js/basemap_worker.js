// The trip map's basemap off the page's main thread (issue 14 section 4, "usable in under 1 s"):
// this module Worker (served from our own origin like every script, so the CSP's 'self' allows
// it) fetches and parses the vendored Natural Earth level and the places, keeps them, and
// answers each request with the level cut to a view (js/basemap_cut.js). Parsing the 1:50m
// TopoJSON (756 kB, 80,617 points) was one long task on the page that held back its first click.
//
// Request: {id, level: "coarse" | "fine", box: Box | null, minPopulation}. Answer: {id, cut} or
// {id, error}.

import { cutLevel, readLevel } from "./basemap_cut.js";

const FILES = { coarse: "countries-110m.json", fine: "countries-50m.json", places: "places.json" };

/** @type {Record<string, Promise<any>>} what was read, once per worker */
const read = {};

/** A vendored file parsed (and for a level, read into parts), once. @param {"coarse" | "fine" | "places"} name */
function load(name) {
  if (!read[name]) {
    const url = new URL(`../vendor/basemap/${FILES[name]}`, import.meta.url);
    read[name] = fetch(url)
      .then((r) => {
        if (!r.ok) throw new Error(`${url}: ${r.status} ${r.statusText}`);
        return r.json();
      })
      .then((json) => (name === "places" ? json : readLevel(json, name)));
    read[name].catch(() => delete read[name]);
  }
  return read[name];
}

self.addEventListener("message", async (/** @type {MessageEvent} */ e) => {
  const { id, level, box, minPopulation } = e.data;
  try {
    const [lv, places] = await Promise.all([load(level), load("places")]);
    self.postMessage({ id, cut: cutLevel(lv, box, places, minPopulation) });
  } catch (err) {
    self.postMessage({ id, error: String(err?.message ?? err) });
  }
});
