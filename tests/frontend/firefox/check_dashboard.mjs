// The dashboard in Debian's Firefox ESR: the fleet page lists the recording, the recording
// page draws its charts, the live route shows its charts and ports (same document).
// Prints one JSON line for tests/frontend/test_firefox.py to judge.
// Usage: node check_dashboard.mjs BASE_URL RECORDING_ID SCREENSHOT_DIR [SIGN_IN_URL]
// (SIGN_IN_URL: a one-time sign-in link, visited first so the pages are signed in)
import { closeKeepingShownErrors, launchFirefox } from "./firefox.mjs";

const [base, recordingId, shots, signIn] = process.argv.slice(2);
const browser = await launchFirefox();
const result = { errors: [], error_steps: [], outside: [] };
let step = "sign-in"; // which step of the walk each error was reported in (result.error_steps)
try {
  const page = await browser.newPage();
  await page.setViewport({ width: 1600, height: 1000 });
  page.on("pageerror", (e) => {
    result.errors.push(String(e));
    result.error_steps.push(step);
  });
  page.on("request", (r) => {
    const url = new URL(r.url());
    if (!["data:", "blob:", "about:"].includes(url.protocol) && url.hostname !== "127.0.0.1") result.outside.push(r.url());
  });
  if (signIn) await page.goto(signIn, { waitUntil: "networkidle0" }); // sets the session cookie, then to /
  step = "fleet";
  await page.goto(`${base}/`, { waitUntil: "networkidle0" });
  await page.waitForSelector(`a[href$="recordings/${recordingId}"]`, { timeout: 120000 });
  result.fleet_links = await page.$$eval('a[href*="recordings/"]', (as) => as.length);
  await page.screenshot({ path: `${shots}/firefox-fleet.png` });
  step = "to the recording";
  await page.goto(`${base}/#/recordings/${recordingId}`, { waitUntil: "networkidle0" });
  // a fragment navigation does not wait for the page's fetches: let the recording draw first,
  // so the reload cuts as few of them as it can
  await page.waitForFunction(() => window.mrec?.recording?.points > 0, { timeout: 120000 });
  step = "reload";
  // Firefox's BiDi reload is now and then refused while the hash navigation settles
  // ("ProtocolError (browsingContext.reload)"): one more try, and the first error is kept.
  try {
    await page.reload({ waitUntil: "networkidle0" });
  } catch (e) {
    if (!String(e).includes("browsingContext.reload")) throw e;
    result.reload_retried = String(e);
    await new Promise((r) => setTimeout(r, 1000));
    await page.reload({ waitUntil: "networkidle0" });
  }
  step = "recording";
  await page.waitForFunction(() => window.mrec?.recording?.points > 0, { timeout: 120000 });
  result.points = await page.evaluate(() => window.mrec.recording.points);
  result.charts = await page.evaluate(() => Object.fromEntries(
    Object.entries(window.mrec.recording.charts).map(([k, u]) => [k, u.data[0].length])));
  await page.screenshot({ path: `${shots}/firefox-recording.png` });
  step = "to live";
  await page.click('nav a[data-nav="live"]');
  await page.waitForFunction(() => window.mrec?.live && document.querySelector("#port-select option"), { timeout: 120000 });
  result.live = await page.evaluate(() => ({
    charts: Object.keys(window.mrec.live.charts),
    state: document.querySelector("#st-state").textContent,
    ports: [...document.querySelectorAll("#port-select option")].map((o) => o.value),
    hash: location.hash,
  }));
  await page.screenshot({ path: `${shots}/firefox-live.png` });
  step = "done";
} catch (e) {
  result.failure = String(e);
} finally {
  await closeKeepingShownErrors(browser, result);
}
console.log(JSON.stringify(result));
