// Debian's Firefox ESR for every walk, with Firefox's own background traffic (updates, telemetry,
// safe browsing) off.
import puppeteer from "puppeteer-core";

const FIREFOX_PREFS = {
  "network.proxy.type": 0,
  "app.update.enabled": false,
  "browser.safebrowsing.malware.enabled": false,
  "browser.safebrowsing.phishing.enabled": false,
  "datareporting.policy.dataSubmissionEnabled": false,
  "toolkit.telemetry.enabled": false,
  "network.captive-portal-service.enabled": false,
  "network.connectivity-service.enabled": false,
};

export function launchFirefox() {
  return puppeteer.launch({
    browser: "firefox",
    executablePath: "/usr/bin/firefox-esr",
    headless: true,
    extraPrefsFirefox: FIREFOX_PREFS,
  });
}

// Closes the browser and keeps only what the pages reported while they were shown: closing the
// browser cuts their requests, and the errors that makes are the walk's, not the pages'.
export async function closeKeepingShownErrors(browser, result) {
  const shown = [...result.errors];
  await browser.close();
  result.errors = shown;
}
