// Formatting numbers, sizes, durations and times the same way everywhere.

export function esc(s) {
  return String(s ?? "").replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);
}

export function num(v, digits = 1) {
  if (v == null || !Number.isFinite(v)) return "–";
  return v.toFixed(digits);
}

export function bytes(n) {
  if (!Number.isFinite(n)) return "–";
  if (n < 1024) return `${n} B`;
  if (n < 1024 * 1024) return `${(n / 1024).toFixed(1)} kB`;
  return `${(n / 1024 / 1024).toFixed(1)} MB`;
}

/** Seconds as h:mm:ss (or m:ss), with tenths when short. */
export function clock(s, tenths = false) {
  if (s == null || !Number.isFinite(s)) return "–";
  const neg = s < 0;
  s = Math.abs(s);
  const h = Math.floor(s / 3600);
  const m = Math.floor((s % 3600) / 60);
  const sec = s % 60;
  const ss = tenths ? sec.toFixed(1).padStart(4, "0") : String(Math.floor(sec)).padStart(2, "0");
  const body = h > 0 ? `${h}:${String(m).padStart(2, "0")}:${ss}` : `${m}:${ss}`;
  return neg ? `-${body}` : body;
}

export function duration(s) {
  if (s == null || !Number.isFinite(s)) return "–";
  if (s < 59.5) return `${s.toFixed(0)} s`;
  if (s < 3599.5) {
    const r = Math.round(s);
    return `${Math.floor(r / 60)} min ${r % 60} s`;
  }
  const m = Math.round(s / 60);
  return `${Math.floor(m / 60)} h ${m % 60} min`;
}

/** An ISO string or ms-since-epoch as "2026-12-13 14:03:07 UTC" (UTC: boards log UTC). */
export function utc(v, withSeconds = true) {
  if (v == null || v === "" || (typeof v === "number" && !(v > 0))) return "–";
  const d = typeof v === "number" ? new Date(v) : new Date(v);
  if (Number.isNaN(d.getTime())) return String(v);
  const iso = d.toISOString();
  return `${iso.slice(0, 10)} ${iso.slice(11, withSeconds ? 19 : 16)} UTC`;
}

export function latlon(lat, lon) {
  if (!Number.isFinite(lat) || !Number.isFinite(lon)) return "no fix";
  const ns = lat >= 0 ? "N" : "S";
  const ew = lon >= 0 ? "E" : "W";
  return `${Math.abs(lat).toFixed(6)}° ${ns}, ${Math.abs(lon).toFixed(6)}° ${ew}`;
}

export function plural(n, word, many) {
  return `${n} ${n === 1 ? word : many || word + "s"}`;
}

/** The header's calibration fact (issue 12: uncalibrated data says so on every page).
 * @param {number | null | undefined} calibrationId */
export function calibrationFact(calibrationId) {
  return calibrationId != null
    ? `<span data-testid="calibration">calibration <b>${esc(calibrationId)}</b></span>`
    : `<span class="badge warn" data-testid="calibration" title="fused with the datasheet's nominal scale factors; the quadrature errors (eqs. 1-3) are not compensated">uncalibrated (nominal datasheet values)</span>`;
}
