// The live page (#/live): pick a port, connect, stream at a rate, watch the fused curves, the
// growing track and the 3D model, and download the board's flash with a progress bar. The same
// charts, fields table, formats and 3D view as a recording's page; the sessions live in the store.

import { api, openLiveSocket } from "./api.js";
import { TimeGroup, panelChart, traceChart, gridSizes, chartPanel, panelsHtml } from "./charts.js";
import { PANELS, TRACE, field, panelsFor } from "./fields.js";
import { esc, duration, num, plural } from "./format.js";
import { Viewer3D } from "./viewer3d.js";
import { mountWizard } from "./calibration_wizard.js";
import { store } from "./store.js";
import { may, mayAnywhere } from "./roles.js";

/**
 * @typedef {import("./contract.js").LiveStatus} LiveStatus
 * @typedef {import("./contract.js").LiveRow} LiveRow
 * @typedef {import("./contract.js").LiveMessage} LiveMessage
 * @typedef {import("./contract.js").FlashProgress} FlashProgress
 */

export const WINDOW_S = 60; // the charts show the last minute
const MAX_POINTS = 100 * WINDOW_S + 200; // 100 Hz for the whole window
const RATES_HZ = [5, 10, 20, 25, 50, 100];

const TEMPLATE = `
  <section class="panel live-controls" aria-label="board connection">
    <div class="control-row">
      <label for="port-select">Port</label>
      <select id="port-select" data-testid="port-select"></select>
      <button id="ports-refresh" type="button" title="List the ports again">Refresh</button>
      <input id="port-manual" type="search" placeholder="or type a port or pyserial URL" size="30" aria-label="port or URL">
      <button id="connect-btn" type="button" class="primary" data-testid="connect">Connect</button>
      <button id="disconnect-btn" type="button" disabled data-testid="disconnect">Disconnect</button>
      <span class="sep"></span>
      <label for="rate-select">Rate</label>
      <select id="rate-select" data-testid="rate-select">
        ${RATES_HZ.map((r) => `<option value="${r}"${r === 25 ? " selected" : ""}>${r} Hz</option>`).join("")}
      </select>
      <button id="start-btn" type="button" disabled data-testid="start">Start</button>
      <button id="stop-btn" type="button" disabled data-testid="stop">Stop</button>
      <span class="sep"></span>
      <button id="flash-btn" type="button" disabled data-testid="download-flash" title="Read the whole flash chip and store it as a dump">Download flash</button>
      <button id="calibrate-btn" type="button" disabled data-testid="calibrate" title="A guided calibration: six faces, three turns, a tumble">Calibrate</button>
      <a id="recording-link" hidden data-testid="recording-link"></a>
    </div>
    <div id="flash-progress" class="flash-progress" hidden>
      <div class="bar" id="flash-bar-wrap"><span id="flash-bar"></span></div>
      <span id="flash-text" data-testid="flash-text"></span>
      <a id="flash-link" hidden></a>
    </div>
    <p id="live-error" class="bad live-error" role="alert" hidden></p>
    <p id="watch-only" class="muted" hidden data-testid="watch-only">You watch the live sessions of your fleets; an operator connects boards, streams and downloads flash.</p>
  </section>

  <section id="calibration-wizard" class="panel calibration-wizard" aria-label="calibration wizard" data-testid="calibration-wizard" hidden></section>

  <section id="board-status" class="board-status" aria-label="board status" data-testid="board-status" aria-live="polite">
    <span class="status-item"><span id="st-dot" class="dot dot-off"></span><b id="st-state" data-testid="state">not connected</b></span>
    <span class="status-item">board <b id="st-board">–</b></span>
    <span class="status-item" title="the board's current calibration; a stream is fused with the one the board had when Start was pressed">calibration <b id="st-calibration" data-testid="calibration">–</b></span>
    <span class="status-item">rate <b id="st-rate">–</b></span>
    <span class="status-item">records <b id="st-records" data-testid="records">0</b></span>
    <span class="status-item">CRC errors <b id="st-crc" data-testid="crc-errors">0</b></span>
    <span class="status-item">gaps <b id="st-gaps">0</b></span>
    <span class="status-item">GPS <b id="st-gps">–</b></span>
    <span class="status-item">delay <b id="st-latency" title="from the serial port to this page (server and browser clocks must agree)">–</b></span>
    <span class="status-item muted" id="st-server"></span>
  </section>

  <div class="rec-grid live-grid">
    <div class="col">
      ${chartPanel(TRACE.id, "Track (GPS fixes, local east/north)", "chart-track")}
      <section class="chart-panel viewer-panel" id="view3d"><h3>3D view <span class="readout muted">the board's model, posed by the live attitude</span></h3>
        <div class="viewer-frame-wrap"></div></section>
    </div>
    <div class="col">${panelsHtml()}</div>
  </div>
`;

/** The live samples of one streaming run, column by column (the charts' data arrays). */
class LiveBuffer {
  constructor() {
    /** @type {Record<string, (number | null)[]>} */
    this.cols = { t_s: [] };
    for (const p of PANELS) for (const f of p.fields) this.cols[f] = [];
    /** GPS fixes only: the extrapolation between them is for the curves. */
    this.track = { t: [], east: [], north: [], lat: [], lon: [] };
    /** @type {{from_s: number, to_s: number, kind: "gap"}[]} */
    this.gaps = [];
    this.lastTick = null;
    this.rows = 0;
  }

  /** @param {LiveRow} r */
  push(r) {
    if (this.lastTick != null && r.tick <= this.lastTick) return false; // a replayed row
    const t = this.cols.t_s;
    if (r.gap_before && t.length) {
      // the board was away: a break in the curves and a red band, as on a recording's page
      this.gaps.push({ from_s: /** @type {number} */ (t[t.length - 1]), to_s: r.t_s, kind: "gap" });
      for (const [name, c] of Object.entries(this.cols)) c.push(name === "t_s" ? r.t_s - 1e-6 : null);
    }
    this.lastTick = r.tick;
    this.rows += 1;
    for (const [name, c] of Object.entries(this.cols)) c.push(r[name] ?? null);
    if (r.fix && r.east_m != null && r.north_m != null) {
      const tr = this.track;
      const n = tr.east.length;
      if (!n || tr.east[n - 1] !== r.east_m || tr.north[n - 1] !== r.north_m) {
        tr.t.push(r.t_s);
        tr.east.push(r.east_m);
        tr.north.push(r.north_m);
        tr.lat.push(r.lat_deg);
        tr.lon.push(r.lon_deg);
      }
    }
    if (t.length > MAX_POINTS) {
      for (const c of Object.values(this.cols)) c.splice(0, c.length - MAX_POINTS);
      const oldest = t[0];
      this.gaps = this.gaps.filter((g) => g.to_s >= oldest);
    }
    return true;
  }

  /** The data of one panel: [t, ...its fields], the very arrays that grow. */
  panelData(p) {
    return [this.cols.t_s, ...p.fields.map((f) => this.cols[f])];
  }

  get newest() {
    const t = this.cols.t_s;
    return t.length ? t[t.length - 1] : null;
  }
}

/**
 * The flash download in words. `unplugs`: how often this page saw the board unplugged during
 * the download (its resumes included); `resumedAt`: the page a resumed download started from.
 * @param {FlashProgress} f
 * @param {LiveStatus | undefined} s
 * @param {{unplugs: number, resumedAt: number | null}} seen
 */
export function flashText(f, s, seen) {
  const total = f.pages_total || s?.board?.page_count || 0;
  if (f.state === "failed") {
    return `download failed: ${f.error || "no reason given"} (${f.pages_done} of ${total} pages kept; press Download flash again to resume)`;
  }
  const away = s?.state === "unplugged";
  // an unplug counts as resumed once the board is back
  const resumed = Math.max(f.reconnects || 0, seen.unplugs - (away ? 1 : 0));
  const extras = [];
  if (f.retries) extras.push(`${plural(f.retries, "page")} re-read`);
  if (seen.resumedAt) extras.push(`resumed at page ${seen.resumedAt}`);
  if (resumed > 0) extras.push(`resumed after ${plural(resumed, "unplug")}`);
  const tail = extras.length ? ` · ${extras.join(" · ")}` : "";
  if (f.state === "done") {
    return `${f.pages_total} pages read in ${duration(f.elapsed_s)} · ${f.duplicate ? "already stored as" : "stored as"} dump ${f.dump_id}${tail}`;
  }
  if (!f.pages_total) return `starting: ${total ? `${total} pages to read` : "asking the board for its flash"}${tail}`;
  const pages = `page ${f.pages_done} of ${f.pages_total}`;
  if (away) return `${pages} · board unplugged: waiting for it to come back${tail}`;
  const eta = f.eta_s == null || !Number.isFinite(f.eta_s) ? "estimating the time left" : `${duration(f.eta_s)} left`;
  return `${pages} · ${eta}${tail}`;
}

/**
 * Mount the live page.
 * @param {HTMLElement} el
 */
export function mount(el) {
  el.innerHTML = TEMPLATE;
  /** @param {string} id @returns {any} */
  const $ = (id) => el.querySelector("#" + id);
  let disposed = false;
  /** @type {string | null} the session this page shows */
  let currentId = null;
  let buffer = new LiveBuffer();
  let dirty = false;
  let lastLatencyAt = 0;
  /** @type {Record<string, {unplugs: number, resumedAt: number | null, lastState: string | null, resuming: boolean}>} */
  const flashSeen = {};

  /** @returns {Record<string, LiveStatus>} */
  const sessions = () => store.get().live.sessions;
  const current = () => (currentId ? sessions()[currentId] : undefined);

  // ---------------- charts: the recording page's, on a window that follows the newest sample
  const host = (id) => /** @type {HTMLElement} */ ($(id).querySelector(".chart-host"));
  let sz = gridSizes(host(PANELS[0].id), host(TRACE.id));
  const group = new TimeGroup();
  /** @type {Record<string, any>} uPlot per panel key (speed, roll, heading, alt) */
  const charts = {};
  /**
   * What the connected board measures (issue 15 item 11): airspeed only where a pitot is fitted
   * (the board's `measures_airspeed`). Unknown until the board says who it is, and false for a
   * board the store has not seen: its differential-pressure noise is not drawn as airspeed.
   * @type {{serial: number | null, known: boolean, measures_airspeed: boolean, calibration_version: number | null}}
   */
  const boardFlags = { serial: null, known: false, measures_airspeed: false, calibration_version: null };
  /** @type {import("./fields.js").Panel[]} the panels as drawn, without what the board does not measure */
  let panels = panelsFor(boardFlags);

  /** @param {import("./fields.js").Panel} p @param {number} i */
  function buildChart(p, i) {
    const last = i === panels.length - 1;
    charts[p.key] = panelChart(host(p.id), group, p, buffer.panelData(p), {
      legendHost: $(p.id).querySelector(".readout"),
      xLabel: last ? "time since the stream started (m:ss)" : "time (m:ss)",
      compactX: !last,
      width: sz.rightW,
      height: sz.plotH,
      zoom: false, // the window scrolls; hover still reads values
    });
  }
  panels.forEach(buildChart);

  /** Redraw the panels whose fields changed with the board's flags, and say what is left out. */
  function applyBoardFlags() {
    const next = panelsFor(boardFlags);
    next.forEach((p, i) => {
      if (p.fields.join() !== panels[i].fields.join()) {
        group.remove(charts[p.key]); // its legend goes with it
        panels[i] = p;
        buildChart(p, i);
        dirty = true;
      }
      panels[i] = p;
      renderPitot(p);
    });
  }

  /**
   * The note on a panel with a field the board does not measure, and the pitot switch an admin
   * uses to say the board has one (or has none): PATCH /api/boards/{serial}.
   * @param {import("./fields.js").Panel} p
   */
  function renderPitot(p) {
    const head = $(p.id).querySelector("h3");
    const airspeedPanel = PANELS.find((q) => q.key === p.key)?.fields.some((n) => field(n).measured_if === "measures_airspeed");
    let box = head.querySelector(".pitot");
    if (!airspeedPanel || boardFlags.serial == null) {
      box?.remove();
      return;
    }
    if (!box) {
      box = document.createElement("span");
      box.className = "pitot panel-note muted";
      box.innerHTML = `<span class="unmeasured-note" data-testid="unmeasured-note"></span>
        <label title="Fitted with a pitot: its airspeed is measured and shown (a board setting)"><input type="checkbox" id="pitot-toggle" data-testid="pitot-toggle"> pitot fitted</label>`;
      head.append(box);
      box.querySelector("input").addEventListener("change", (e) => setPitot(/** @type {HTMLInputElement} */ (e.target)));
    }
    const note = /** @type {HTMLElement} */ (box.querySelector(".unmeasured-note"));
    note.dataset.unmeasured = p.unmeasured.join(",");
    note.textContent = p.unmeasured.length ? `${p.unmeasured.map((n) => field(n).label).join(", ")}: not measured on this board (no pitot)` : "";
    const toggle = /** @type {HTMLInputElement} */ (box.querySelector("input"));
    toggle.checked = boardFlags.measures_airspeed;
    const admin = may("board.edit", current()?.fleet_id);
    toggle.disabled = !admin || !boardFlags.known;
    toggle.title = !admin
      ? "only a fleet admin changes a board's settings"
      : !boardFlags.known
        ? "the board is stored once it has recorded (Start) or its flash was downloaded"
        : "";
  }

  /** @param {HTMLInputElement} toggle */
  async function setPitot(toggle) {
    const serial = boardFlags.serial;
    if (serial == null) return;
    toggle.disabled = true;
    const b = await guarded(() => api.editBoard(serial, { measures_airspeed: toggle.checked, clear_transport_profile: false }));
    if (b && boardFlags.serial === serial) boardFlags.measures_airspeed = b.measures_airspeed;
    applyBoardFlags();
  }

  /** Ask the store what the session's board measures, once per board (again once it is stored). */
  let boardAsked = ""; // the last question: board serial, and whether it had recorded by then
  async function syncBoard(s) {
    const serial = s?.board?.serial ?? null;
    const ask = `${serial}:${s?.recording_id != null}`;
    if (ask === boardAsked || (serial === boardFlags.serial && boardFlags.known)) return;
    boardAsked = ask;
    if (serial !== boardFlags.serial) Object.assign(boardFlags, { serial, known: false, measures_airspeed: false, calibration_version: null });
    if (serial != null) {
      try {
        const b = await api.board(serial);
        if (boardFlags.serial !== serial || disposed) return;
        Object.assign(boardFlags, { known: true, measures_airspeed: b.measures_airspeed, calibration_version: b.calibration_version });
      } catch (err) {
        if (/** @type {any} */ (err).status !== 404) showError(`board ${serial}: ${err.message}`);
      }
    }
    if (!disposed) {
      applyBoardFlags();
      showCalibration();
    }
  }

  /** Uncalibrated data says so on every page (issue 12): a board never calibrated (or never stored) streams on the datasheet's nominal values. */
  function showCalibration() {
    const mark = $("st-calibration");
    const uncalibrated = boardFlags.serial != null && boardFlags.calibration_version == null;
    mark.textContent = boardFlags.serial == null ? "–" : uncalibrated ? "uncalibrated (nominal datasheet values)" : `v${boardFlags.calibration_version}`;
    mark.classList.toggle("badge", uncalibrated);
    mark.classList.toggle("warn", uncalibrated);
  }
  const trace = traceChart(host(TRACE.id), buffer.track, { width: sz.leftW, height: sz.traceH });
  const viewHost = $("view3d").querySelector(".viewer-frame-wrap");
  viewHost.style.height = `${sz.viewH}px`;
  const viewer = new Viewer3D(viewHost, "The 3D model appears here once a board is connected.");

  function resetCurves() {
    buffer = new LiveBuffer();
    panels.forEach((p) => charts[p.key].setData(buffer.panelData(p), false));
    group.setBands([]);
    trace.setTrack(buffer.track);
    dirty = true;
  }

  function draw() {
    if (disposed) return;
    if (dirty) {
      dirty = false;
      const tMax = buffer.newest ?? WINDOW_S;
      const tMin = Math.max(buffer.cols.t_s.length ? /** @type {number} */ (buffer.cols.t_s[0]) : 0, tMax - WINDOW_S);
      for (const p of panels) charts[p.key].setData(buffer.panelData(p), false);
      group.setZoom(tMin, Math.max(tMax, tMin + 1));
      group.setBands(buffer.gaps);
      if (buffer.newest != null) group.setPlayhead(buffer.newest); // the readouts rest on "now"
      trace.setTrack(buffer.track);
    }
    requestAnimationFrame(draw);
  }

  // ---------------- status
  function showError(text) {
    if (disposed) return; // an answer that came after the page was left: another view owns `el` now
    $("live-error").textContent = text || "";
    $("live-error").hidden = !text;
  }

  /** @template T @param {() => Promise<T>} fn */
  async function guarded(fn) {
    showError("");
    try {
      return await fn();
    } catch (err) {
      showError(err.message || String(err));
    }
    return null;
  }

  /** Records of the run shown: kept when the stream stops (the status then counts no stream). */
  function recordsShown(s) {
    const known = s.recording_id != null ? store.get().live.records[s.recording_id] : undefined;
    if (s.streaming) return Math.max(s.records, buffer.rows);
    return Math.max(s.records, known ?? 0);
  }

  function noteRecords(s) {
    if (s.recording_id == null) return;
    const records = { ...store.get().live.records };
    const before = records[s.recording_id] ?? 0;
    records[s.recording_id] = Math.max(before, s.streaming ? Math.max(s.records, buffer.rows) : s.records);
    if (records[s.recording_id] !== before) store.set("live", { records });
  }

  /** The stored count is the truth once a run has closed: ask for it. @param {number} recordingId */
  async function settleRecords(recordingId) {
    try {
      const rec = await api.recording(recordingId);
      const records = { ...store.get().live.records, [recordingId]: rec.n_samples };
      store.set("live", { records });
      renderStatus();
    } catch (_) {
      /* the count seen live stays on screen */
    }
  }

  /**
   * The connect, stream and flash controls for whoever may use them on what the page shows: an
   * open session by the role in its fleet (its board's); no session, by whether some fleet of
   * theirs lets them connect a board. A viewer there watches (the server refuses them anyway).
   * @param {LiveStatus | undefined} s
   */
  function renderControlsFor(s) {
    const open = Boolean(s) && s.state !== "closed";
    const controls = open ? may("live.control", s.fleet_id) : mayAnywhere("live.control");
    el.querySelector(".live-controls")?.classList.toggle("watch-only", !controls);
    $("watch-only").hidden = controls;
    $("watch-only").textContent = open
      ? "You watch this session: in its board's fleet you are a viewer; an operator there connects, streams and downloads flash."
      : "You watch the live sessions of your fleets; an operator connects boards, streams and downloads flash.";
  }

  function renderStatus() {
    if (disposed) return;
    const s = current();
    renderControlsFor(s);
    const connected = Boolean(s) && s.state === "connected";
    const flashRunning = Boolean(s?.flash) && s.flash.state === "running";
    $("connect-btn").disabled = Boolean(s) && s.state !== "closed";
    $("disconnect-btn").disabled = !s || s.state === "closed";
    const calibrating = Boolean(s?.calibrating); // the wizard owns the stream: its session is the recording
    $("start-btn").disabled = !connected || s.streaming || flashRunning || calibrating;
    $("stop-btn").disabled = !connected || !s.streaming || calibrating;
    $("stop-btn").title = calibrating ? "The calibration owns the stream: cancel the calibration to stop it" : "";
    $("flash-btn").disabled = !connected || flashRunning || calibrating;
    $("calibrate-btn").disabled = !connected || flashRunning;
    $("st-dot").className = "dot " + (!s ? "dot-off" : s.state === "connected" ? "dot-on" : s.state === "unplugged" ? "dot-warn" : "dot-off");
    $("st-state").textContent = !s ? "not connected" : s.state === "unplugged" ? "unplugged — waiting for the board" : s.state;
    $("st-board").textContent = s?.board?.serial != null ? `${s.board.serial}${s.board.firmware ? " fw " + s.board.firmware : ""}` : "–";
    $("st-rate").textContent = s && s.streaming ? `${num(s.rate_hz, 0)} Hz (measured ${num(s.measured_rate_hz, 1)})` : s ? "stopped" : "–";
    $("st-records").textContent = s ? String(recordsShown(s)) : "0";
    $("st-crc").textContent = s ? String(s.crc_errors) : "0";
    $("st-gaps").textContent = s ? `${s.gaps} (${plural(s.missing_records, "record")})` : "0";
    if (s && s.streaming && s.rate_hz) $("rate-select").value = String(Math.round(s.rate_hz));
    $("st-gps").textContent = s?.gps ? `${s.gps.fix_name} · ${s.gps.sats} sats` : "–";
    const link = $("recording-link");
    link.hidden = !(s && s.recording_id != null);
    if (!link.hidden) {
      link.href = `#/recordings/${s.recording_id}`;
      link.textContent = s.streaming ? `recording ${s.recording_id} (growing)` : `open recording ${s.recording_id}`;
    }
    renderFlash();
  }

  function renderFlash() {
    const s = current();
    const f = s?.flash;
    const box = $("flash-progress");
    if (!f) {
      box.hidden = true;
      return;
    }
    box.hidden = false;
    const frac = f.pages_total ? f.pages_done / f.pages_total : 0;
    $("flash-bar").style.width = `${(100 * frac).toFixed(1)}%`;
    $("flash-bar-wrap").className = "bar" + (f.state === "done" ? " done" : f.state === "failed" ? " bad" : "");
    const link = $("flash-link");
    link.hidden = !(f.state === "done" && f.dump_id != null && s.board?.serial != null);
    if (!link.hidden) {
      link.href = `#/?board=${encodeURIComponent(String(s.board.serial))}`;
      link.textContent = "its recordings (once fused)";
    }
    $("flash-text").textContent = flashText(f, s, flashSeen[s.id] || { unplugs: 0, resumedAt: null });
  }

  /** What this page saw of a download: unplugs (resumes included) and where a resume began. */
  function noteFlash(s, f) {
    const seen = (flashSeen[s.id] ||= { unplugs: 0, resumedAt: null, lastState: null, resuming: false });
    if (seen.lastState !== "running" && f.state === "running") {
      // the same download pressed again after a failure, or a new one
      if (seen.lastState === "failed") seen.resuming = true;
      else Object.assign(seen, { unplugs: 0, resumedAt: null, resuming: false });
    }
    if (seen.resuming && f.state === "running" && f.pages_done > 0) {
      seen.resumedAt = f.pages_done; // the first report of a resumed download: where it starts
      seen.resuming = false;
    }
    seen.lastState = f.state;
  }

  /** @param {LiveStatus} s the new status of a session */
  function updateSession(s) {
    const prev = sessions()[s.id];
    const seen = flashSeen[s.id];
    if (prev && prev.state !== "unplugged" && s.state === "unplugged" && s.flash && s.flash.state !== "done" && seen) seen.unplugs += 1;
    if (s.flash) noteFlash(s, s.flash);
    store.set("live", { sessions: { ...sessions(), [s.id]: s } });
    if (s.id !== currentId) return;
    if (prev && prev.recording_id !== s.recording_id && s.recording_id != null && s.streaming) resetCurves();
    noteRecords(s);
    if (prev && prev.streaming && !s.streaming && s.recording_id != null) settleRecords(s.recording_id);
    if (s.viewer) viewer.attach({ ...s.viewer });
    syncBoard(s);
    renderStatus();
  }

  /** @param {LiveMessage} msg */
  function onMessage(msg) {
    if (msg.type === "sessions") {
      store.set("live", { sessions: Object.fromEntries(msg.sessions.map((s) => [s.id, s])) });
      if (!currentId || !sessions()[currentId]) {
        const first = msg.sessions.find((s) => s.state !== "closed");
        if (first) {
          currentId = first.id;
          resetCurves();
          if (first.viewer) viewer.attach({ ...first.viewer });
        }
      }
      syncBoard(current());
      renderStatus();
    } else if (msg.type === "status") {
      updateSession(msg.session);
    } else if (msg.type === "samples" && msg.session === currentId) {
      let added = false;
      for (const r of msg.rows) added = buffer.push(r) || added;
      if (added) dirty = true;
      const last = msg.rows[msg.rows.length - 1];
      const now = performance.timeOrigin + performance.now();
      if (last?.rx_ms != null && now - lastLatencyAt > 500) {
        lastLatencyAt = now;
        $("st-latency").textContent = `${num(now - last.rx_ms, 0)} ms`;
      }
    } else if (msg.type === "flash") {
      const s = sessions()[msg.session];
      if (s) updateSession({ ...s, flash: msg.flash });
    } else if (msg.type === "closed") {
      const s = sessions()[msg.session];
      if (s) updateSession({ ...s, state: "closed", streaming: false });
    }
  }

  // ---------------- ports and buttons
  function selectedPort() {
    return $("port-manual").value.trim() || $("port-select").value;
  }

  async function refreshPorts() {
    const list = await guarded(api.live.ports);
    if (!list) return;
    const sel = $("port-select");
    const keep = sel.value;
    sel.innerHTML = list.length
      ? list.map((p) => {
          const text = p.description && p.description !== "n/a" ? `${p.port} — ${p.description}` : p.port;
          // another fleet's session on it: "in use", nothing more (docs/security.md)
          const state = p.session_id ? " (connected)" : p.in_use ? " (in use)" : "";
          return `<option value="${esc(p.port)}"${p.in_use && !p.session_id ? " disabled" : ""}>${esc(text)}${state}</option>`;
        }).join("")
      : `<option value="">no ports found: plug a board in, or type a port</option>`;
    if ([...sel.options].some((o) => o.value === keep)) sel.value = keep;
  }

  $("ports-refresh").addEventListener("click", refreshPorts);
  $("connect-btn").addEventListener("click", () => guarded(async () => {
    const port = selectedPort();
    if (!port) throw new Error("choose a port first (or type one)");
    const s = await api.live.connect(port);
    if (currentId !== s.id) {
      currentId = s.id;
      resetCurves();
    }
    updateSession(s);
    refreshPorts();
  }));
  $("disconnect-btn").addEventListener("click", () => guarded(async () => {
    if (currentId) await api.live.disconnect(currentId);
  }));
  $("start-btn").addEventListener("click", () => guarded(async () => {
    const s = await api.live.start(currentId, Number($("rate-select").value));
    resetCurves();
    updateSession(s);
  }));
  $("stop-btn").addEventListener("click", () => guarded(async () => updateSession(await api.live.stop(currentId))));
  $("flash-btn").addEventListener("click", () => guarded(async () => updateSession(await api.live.downloadFlash(currentId))));
  const wizard = mountWizard($("calibration-wizard"), () => currentId, showError);
  $("calibrate-btn").addEventListener("click", () => wizard.start());

  let resizeTimer = null;
  function onResize() {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(() => {
      sz = gridSizes(host(PANELS[0].id), host(TRACE.id));
      for (const u of group.charts) u.setSize({ width: sz.rightW, height: sz.plotH });
      trace.setSize({ width: sz.leftW, height: sz.traceH });
      viewHost.style.height = `${sz.viewH}px`;
    }, 120);
  }
  window.addEventListener("resize", onResize);

  const socket = openLiveSocket(onMessage, (up) => {
    store.set("live", { server: up });
    $("st-server").textContent = up ? "" : "· server connection lost, retrying";
  });
  refreshPorts();
  renderStatus();
  requestAnimationFrame(draw);

  // For the browser tests and for people poking at the page from the console.
  window.mrec = Object.assign(window.mrec || {}, {
    live: { charts, trace, group, viewer, boardFlags, get buffer() { return buffer; }, get sessionId() { return currentId; } },
  });

  return {
    update() {},
    dispose() {
      disposed = true;
      wizard.dispose();
      socket.close();
      window.removeEventListener("resize", onResize);
      viewer.dispose();
      group.destroy();
      trace.destroy();
      if (window.mrec) delete window.mrec.live;
    },
  };
}
