// The trip page in Debian's Firefox ESR: the basemap is drawn by its Web Worker (the page itself
// fetches no basemap file), the event table lists the trip's events, and a click on an event's
// row selects it on the map and moves the time axis's cursor to it (a second row moves it again).
// Prints one JSON line for tests/frontend/test_firefox.py to judge.
// Usage: node check_trip.mjs BASE_URL DUMP_ID SCREENSHOT_DIR SIGN_IN_URL
import { closeKeepingShownErrors, launchFirefox } from "./firefox.mjs";

const [base, dumpId, shots, signIn] = process.argv.slice(2);
const browser = await launchFirefox();
const result = { errors: [], outside: [], cursor_x: [] };
try {
  const page = await browser.newPage();
  await page.setViewport({ width: 1280, height: 900 });
  page.on("pageerror", (e) => result.errors.push(String(e)));
  page.on("request", (r) => {
    const url = new URL(r.url());
    if (!["data:", "blob:", "about:"].includes(url.protocol) && url.hostname !== "127.0.0.1") result.outside.push(r.url());
  });
  await page.goto(signIn, { waitUntil: "networkidle0" }); // sets the session cookie, then to /
  await page.goto(`${base}/#/dumps/${dumpId}/trip`, { waitUntil: "networkidle0" });
  await page.waitForFunction(() => window.mrec?.trip?.map?.basemap, { timeout: 120000 });
  result.basemap = await page.evaluate(() => {
    const b = window.mrec.trip.map.basemap;
    const c = document.querySelector(".trip-map canvas");
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let painted = 0;
    for (let i = 3; i < d.length; i += 4) if (d[i] > 0) painted++;
    return {
      level: b.level,
      land: b.land.getLayers().length,
      points: b.points,
      painted_px: painted,
      // what the page fetched itself: the basemap's files are the worker's requests, not these
      page_fetched: performance.getEntriesByType("resource").map((e) => e.name).filter((u) => u.includes("/vendor/basemap/")),
    };
  });
  result.events = await page.evaluate(() => window.mrec.trip.data.events.map((e) => e.id));
  result.rows = await page.$$eval("#events-table tbody tr[data-event]", (rows) => rows.map((r) => Number(r.dataset.event)));
  for (const id of result.rows.slice(0, 2)) {
    await page.click(`#events-table tr[data-event="${id}"] .figure`);
    await page.waitForFunction(
      (id) => document.querySelector(`#events-table tr[data-event="${id}"]`)?.classList.contains("selected")
        && document.querySelector(`.trip-map .map-event.selected [data-event="${id}"]`)
        && document.querySelector(`[data-testid=trip-axis] .axis-event.selected[data-event="${id}"]`)
        && document.querySelector("[data-testid=trip-axis] .axis-cursor"),
      { timeout: 60000 },
      id,
    );
    result.cursor_x.push(await page.$eval("[data-testid=trip-axis] .axis-cursor", (l) => Number(l.getAttribute("x1"))));
    result.hash = await page.evaluate(() => location.hash);
  }
  await page.screenshot({ path: `${shots}/firefox-trip.png` });
} catch (e) {
  result.failure = String(e);
} finally {
  await closeKeepingShownErrors(browser, result);
}
console.log(JSON.stringify(result));
