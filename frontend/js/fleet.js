// The fleet overview: every board with its last dump, calibration and recording count,
// and the recordings list, sortable and filterable by board and date (kept in the URL).

import { api } from "./api.js";
import { esc, utc, duration, num } from "./format.js";
import { replaceParams } from "./url.js";
import { store } from "./store.js";
import { may } from "./roles.js";

/**
 * @typedef {import("./contract.js").Board} Board
 * @typedef {import("./contract.js").Recording} Recording
 * @typedef {import("./contract.js").Summary} Summary
 */

/**
 * A board row's airspeed cell: whether a pitot is fitted (its airspeed shown), a switch for an
 * admin of its fleet (issue 15 item 11), a word for everyone else.
 * @param {Board} b @param {boolean} isAdmin
 */
export function pitotCell(b, isAdmin) {
  const title = b.measures_airspeed ? "Fitted with a pitot: its airspeed is shown" : "No pitot: its airspeed is not shown";
  if (!isAdmin) return `<span class="muted" title="${title}">${b.measures_airspeed ? "pitot fitted" : "no pitot"}</span>`;
  return `<label title="${title}"><input type="checkbox" data-pitot="${esc(b.serial)}"${b.measures_airspeed ? " checked" : ""}> pitot fitted</label><span class="bad pitot-error" role="alert"></span>`;
}

/**
 * "Truck 7 (#4242)", or "board #4242" while the board has no name of its own.
 * @param {{serial: number, name?: string | null}} b
 */
export function boardLabel(b) {
  const plain = !b.name || b.name === `board ${b.serial}`;
  return plain ? `board #${b.serial}` : `${b.name} (#${b.serial})`;
}

/** @param {Board} b */
function calibrationBadge(b) {
  const v = b.calibration_version;
  const st = b.calibration_status;
  if (v != null && st.state === "due") {
    return `<span class="badge warn" data-testid="calibration-due" title="installed ${esc(st.calibrated_at)}; its fleet calibrates every ${esc(Math.round(st.interval_days))} days">calibration due (v${esc(v)})</span>`;
  }
  if (v != null) return `<span class="badge ok" title="per-board calibration in use; due ${esc(st.due_at)}">calibrated v${esc(v)}</span>`;
  return `<span class="badge warn" title="nominal datasheet scale factors; quadrature errors not compensated">nominal (not calibrated)</span>`;
}

/**
 * Event counts by severity as badges ("2 high · 1 medium · 4 low"); "none" when there are none.
 * @param {{high: number, medium: number, low: number, excursions?: number} | undefined} c
 */
export function countsHtml(c) {
  if (!c) return `<span class="muted">–</span>`;
  const parts = [];
  if (c.high) parts.push(`<span class="badge bad" data-severity="high" title="events that fail the profile">${c.high} high</span>`);
  if (c.medium) parts.push(`<span class="badge warn" data-severity="medium">${c.medium} medium</span>`);
  if (c.low) parts.push(`<span class="badge" data-severity="low">${c.low} low</span>`);
  if (c.excursions) parts.push(`<span class="badge warn" title="minutes beyond the profile's temperature or altitude limits">${c.excursions} min excursion</span>`);
  return parts.length ? parts.join(" ") : `<span class="muted">none</span>`;
}

/** A key that puts the worst trips first: high, then medium, then low counts. */
export const badnessKey = (c) => (c ? c.high * 1e8 + (c.excursions ? 1e7 : 0) + c.medium * 1e4 + c.low : -1);

/** @param {Recording} r @returns {Summary} */
const summaryOf = (r) => r.summary;

const COLUMNS = [
  { key: "board", label: "Board", get: (r, ctx) => ctx.boardName(r), sort: (r, ctx) => ctx.boardName(r) },
  { key: "start", label: "Start (UTC)", get: (r) => `<a href="#/recordings/${r.id}">${esc(r.start_utc_ms > 0 ? utc(r.start_utc_ms) : `segment ${r.segment_index}, clock not set`)}</a>`, sort: (r) => r.start_utc_ms ?? 0 },
  { key: "duration", label: "Duration", num: true, get: (r) => esc(duration(r.duration_s)), sort: (r) => r.duration_s },
  { key: "trigger", label: "Trigger", get: (r) => esc(r.trigger), sort: (r) => r.trigger },
  { key: "distance", label: "Distance", num: true, get: (r) => distanceText(summaryOf(r).distance_m), sort: (r) => summaryOf(r).distance_m ?? 0 },
  { key: "vmax", label: "Max speed", num: true, get: (r) => speedText(summaryOf(r).max_speed_mps), sort: (r) => summaryOf(r).max_speed_mps ?? 0 },
  { key: "samples", label: "Samples", num: true, get: (r) => `${esc(r.n_samples)} <span class="muted">@ ${num(r.rate_hz, 0)} Hz</span>`, sort: (r) => r.n_samples },
  { key: "source", label: "From", get: (r) => (r.source === "live" || r.dump_id == null ? "live" : `dump ${esc(r.dump_id)} · <a href="#/dumps/${esc(r.dump_id)}/trip" title="The whole trip of this dump">trip</a>`), sort: (r) => r.dump_id ?? 0 },
];

function distanceText(m) {
  if (m == null || !Number.isFinite(m)) return "–";
  return m >= 1000 ? `${(m / 1000).toFixed(2)} km` : `${m.toFixed(0)} m`;
}
function speedText(v) {
  if (v == null || !Number.isFinite(v)) return "–";
  return `${v.toFixed(1)} m/s`;
}

/**
 * Mount the fleet overview.
 * @param {HTMLElement} el
 * @param {{params: URLSearchParams}} route
 * @param {{openPicker: () => void}} app
 */
export async function mount(el, { params }, app) {
  el.innerHTML = `<section class="panel" id="boards"><div class="panel-head"><h2>Boards</h2><span class="muted count"></span></div><div class="body">Loading…</div></section>
    <section class="panel" id="trips"><div class="panel-head"><h2>Trips</h2><span class="muted">one per dump, the worst first</span><span class="muted count"></span></div><div class="body">Loading…</div></section>
    <section class="panel" id="recordings"><div class="panel-head"><h2>Recordings</h2>
      <div class="filters">
        <label>Board <select name="board"><option value="">all boards</option></select></label>
        <label>From <input type="date" name="from"></label>
        <label>To <input type="date" name="to"></label>
        <button type="button" name="reset">Show all</button>
      </div><span class="muted count"></span></div><div class="body">Loading…</div></section>`;
  const state = {
    board: params.get("board") || "",
    from: params.get("from") || "",
    to: params.get("to") || "",
    sort: params.get("sort") || "start",
    dir: params.get("dir") || "desc",
    /** @type {Board[]} */
    boards: [],
    /** @type {Recording[]} */
    recordings: [],
  };
  const recPanel = el.querySelector("#recordings");
  const boardSel = recPanel.querySelector('select[name="board"]');
  const fromIn = recPanel.querySelector('input[name="from"]');
  const toIn = recPanel.querySelector('input[name="to"]');
  fromIn.value = state.from;
  toIn.value = state.to;

  const boardById = new Map();
  const ctx = {
    /** @param {Recording} r */
    boardName: (r) => {
      const b = boardById.get(r.board_serial) || { serial: r.board_serial, name: r.board_name };
      return esc(boardLabel(b));
    },
  };

  function saveParams() {
    const p = new URLSearchParams();
    for (const k of ["board", "from", "to"]) if (state[k]) p.set(k, state[k]);
    if (state.sort !== "start") p.set("sort", state.sort);
    if (state.dir !== "desc") p.set("dir", state.dir);
    replaceParams(p);
  }

  function renderBoards() {
    const body = el.querySelector("#boards .body");
    el.querySelector("#boards .count").textContent = state.boards.length ? `${state.boards.length}` : "";
    if (!state.boards.length) {
      body.innerHTML = `<div class="empty"><h2>No boards yet</h2>
        <p>Boards appear here when their first flash dump arrives. Drag a dump file (the board's flash image, e.g. <code>board-0042.bin</code>) anywhere onto this page, or choose files.</p>
        <p>To try mrec with simulated boards, run <code>make demo</code>.</p>
        <div class="actions"><button type="button" class="primary" data-pick>Choose dump files…</button></div></div>`;
      body.querySelector("[data-pick]").addEventListener("click", () => app.openPicker());
      return;
    }
    body.innerHTML = `<div class="table-scroll"><table class="data" id="boards-table"><thead><tr>
      <th>Board</th><th>Calibration</th><th>Events</th><th class="num">Recordings</th><th class="num">Dumps</th><th>Last dump received</th><th>Last recorded (UTC)</th><th title="Airspeed is shown only for a board fitted with a pitot">Airspeed</th><th>Notes</th></tr></thead>
      <tbody>${[...state.boards]
        .sort((a, b) => badnessKey(b.event_counts) - badnessKey(a.event_counts)) // a box that had a bad trip comes first
        .map(
          (b) => `<tr class="link${b.trips_failed ? " flagged" : ""}" data-board="${b.serial}" title="Show this board's recordings">
            <td><b>${esc(boardLabel(b))}</b> <a href="#/boards/${b.serial}" class="board-page" title="The board's page: name and notes, calibration history, roll back">board page</a>${b.trips_failed ? ` <span class="badge bad" title="trips whose verdict is fail for the ${esc(b.transport_profile)} profile">${b.trips_failed} failed ${b.trips_failed === 1 ? "trip" : "trips"}</span>` : ""}</td><td>${calibrationBadge(b)}</td>
            <td class="events" data-testid="board-events">${countsHtml(b.event_counts)}${b.events_unreviewed ? ` <span class="muted">· ${b.events_unreviewed} unreviewed</span>` : ""}</td>
            <td class="num">${esc(b.n_recordings ?? 0)}</td><td class="num">${esc(b.n_dumps ?? "–")}</td>
            <td>${b.last_dump_id != null ? `<span title="dump ${esc(b.last_dump_id)}">${esc(utc(b.last_dump_at))}</span>` : "–"}</td><td>${esc(utc(b.last_recorded_utc))}</td>
            <td class="pitot">${pitotCell(b, may("board.edit", b.fleet_id))}</td>
            <td class="muted">${esc(b.notes || "")}</td></tr>`,
        )
        .join("")}</tbody></table></div>`;
    body.querySelectorAll("input[data-pitot]").forEach((input) =>
      input.addEventListener("change", () => setPitot(/** @type {HTMLInputElement} */ (input))),
    );
    body.querySelectorAll("tr[data-board]").forEach((tr) =>
      tr.addEventListener("click", (e) => {
        if (/** @type {HTMLElement} */ (e.target).closest("a, label")) return; // its own link (the board page), the pitot switch
        state.board = tr.dataset.board;
        boardSel.value = state.board;
        saveParams();
        renderTrips();
        loadRecordings();
      }),
    );
  }

  /** An admin's pitot switch on a board row: PATCH the board, then show what the server kept. @param {HTMLInputElement} input */
  async function setPitot(input) {
    const serial = Number(input.dataset.pitot);
    input.disabled = true;
    const note = /** @type {HTMLElement} */ (input.closest("td").querySelector(".pitot-error"));
    try {
      const b = await api.editBoard(serial, { measures_airspeed: input.checked, clear_transport_profile: false });
      boardById.set(serial, b);
      state.boards = state.boards.map((x) => (x.serial === serial ? b : x));
      store.set("fleet", { boards: state.boards });
      input.checked = b.measures_airspeed;
      note.textContent = "";
    } catch (err) {
      input.checked = !input.checked; // not changed: the box says what the board has
      note.textContent = err.message;
    }
    input.disabled = false;
  }

  function renderBoardOptions() {
    boardSel.innerHTML =
      `<option value="">all boards</option>` + state.boards.map((b) => `<option value="${b.serial}">${esc(boardLabel(b))}</option>`).join("");
    boardSel.value = state.board;
  }

  function sorted(rows) {
    const col = COLUMNS.find((c) => c.key === state.sort) || COLUMNS[1];
    const sign = state.dir === "asc" ? 1 : -1;
    return [...rows].sort((a, b) => {
      const x = col.sort(a, ctx);
      const y = col.sort(b, ctx);
      if (x < y) return -sign;
      if (x > y) return sign;
      return (a.id - b.id) * sign;
    });
  }

  function renderRecordings() {
    const body = recPanel.querySelector(".body");
    const rows = state.recordings;
    recPanel.querySelector(".count").textContent = rows.length ? `${rows.length} shown` : "";
    if (!rows.length) {
      const filtered = state.board || state.from || state.to;
      body.innerHTML = filtered
        ? `<div class="empty"><h2>No recordings match</h2><p>Nothing recorded ${state.board ? "by this board " : ""}${state.from || state.to ? "in these dates " : ""}. Widen the dates or pick another board.</p>
           <div class="actions"><button type="button" data-reset>Show all recordings</button></div></div>`
        : `<div class="empty"><h2>No recordings yet</h2><p>Upload a flash dump: drag one or more files anywhere onto this page or use <b>Upload dumps…</b> at the top. Each triggered recording on the board becomes one row here.</p></div>`;
      const reset = body.querySelector("[data-reset]");
      if (reset) reset.addEventListener("click", resetFilters);
      return;
    }
    body.innerHTML = `<div class="table-scroll"><table class="data" id="recordings-table"><thead><tr>
      ${COLUMNS.map(
        (c) =>
          `<th class="sortable${c.num ? " num" : ""}" data-key="${c.key}" ${state.sort === c.key ? `aria-sort="${state.dir === "asc" ? "ascending" : "descending"}"` : ""} title="Sort by ${c.label.toLowerCase()}">${c.label}</th>`,
      ).join("")}
      </tr></thead><tbody>${sorted(rows)
        .map(
          (r) =>
            `<tr class="link" data-recording="${r.id}">${COLUMNS.map((c) => `<td class="${c.num ? "num" : ""}">${c.get(r, ctx)}</td>`).join("")}</tr>`,
        )
        .join("")}</tbody></table></div>`;
    body.querySelectorAll("th[data-key]").forEach((th) =>
      th.addEventListener("click", () => {
        const key = th.dataset.key;
        state.dir = state.sort === key && state.dir === "desc" ? "asc" : "desc";
        state.sort = key;
        saveParams();
        renderRecordings();
      }),
    );
    body.querySelectorAll("tr[data-recording]").forEach((tr) =>
      tr.addEventListener("click", (e) => {
        if (e.target.closest("a")) return; // the link itself navigates (and middle-clicks open tabs)
        const url = `#/recordings/${tr.dataset.recording}`;
        if (e.ctrlKey || e.metaKey) window.open(url, "_blank");
        else location.hash = url;
      }),
    );
  }

  function resetFilters() {
    state.board = state.from = state.to = "";
    boardSel.value = fromIn.value = toIn.value = "";
    saveParams();
    renderTrips();
    loadRecordings();
  }

  /** @type {import("./contract.js").Dump[]} */
  let dumpRows = [];
  function renderTrips() {
    const panel = el.querySelector("#trips");
    const body = panel.querySelector(".body");
    const rows = dumpRows.filter((d) => !state.board || String(d.board_serial) === state.board);
    panel.querySelector(".count").textContent = rows.length ? `${rows.length}` : "";
    if (!rows.length) {
      body.innerHTML = `<p class="muted">No trips${state.board ? " of this board" : ""} yet: each uploaded dump becomes a trip.</p>`;
      return;
    }
    const verdictBadge = (v) => (v ? `<span class="badge ${v === "fail" ? "bad" : v === "pass" ? "ok" : "warn"}">${esc(v)}</span>` : `<span class="muted">no trip yet</span>`);
    body.innerHTML = `<div class="table-scroll"><table class="data" id="trips-table"><thead><tr>
      <th>Trip</th><th>Board</th><th>Received</th><th>Verdict</th><th>Events</th><th class="num">Unreviewed</th><th class="num">Recordings</th><th>File</th></tr></thead>
      <tbody>${[...rows]
        .sort((a, b) => badnessKey(b.event_counts) - badnessKey(a.event_counts) || b.id - a.id)
        .map((d) => {
          const b = boardById.get(d.board_serial);
          return `<tr class="link${d.trip_verdict === "fail" ? " flagged" : ""}" data-dump="${d.id}" title="Open the trip">
            <td><a href="#/dumps/${d.id}/trip">dump ${d.id}</a></td><td>${esc(b ? boardLabel(b) : d.board_serial != null ? `board #${d.board_serial}` : "–")}</td>
            <td>${esc(utc(d.received_at))}</td><td>${verdictBadge(d.trip_verdict)}${d.trip_profile ? ` <span class="muted">${esc(d.trip_profile)}</span>` : ""}${d.trip_error ? ` <span class="muted" title="${esc(d.trip_error)}">no trip</span>` : ""}</td>
            <td class="events" data-testid="dump-events">${countsHtml(d.event_counts)}</td><td class="num">${esc(d.events_unreviewed ?? 0)}</td>
            <td class="num">${esc(d.recording_ids.length)}</td><td class="muted">${esc(d.filename || d.source)}</td></tr>`;
        })
        .join("")}</tbody></table></div>`;
    body.querySelectorAll("tr[data-dump]").forEach((tr) =>
      tr.addEventListener("click", (e) => {
        if (e.target.closest("a")) return;
        location.hash = `#/dumps/${tr.dataset.dump}/trip`;
      }),
    );
  }

  async function loadTrips() {
    try {
      dumpRows = await api.dumps({ limit: 500 });
    } catch (err) {
      el.querySelector("#trips .body").innerHTML = `<p class="bad">Could not load the trips: ${esc(err.message)}</p>`;
      return;
    }
    renderTrips();
  }

  async function loadBoards() {
    try {
      state.boards = await api.boards();
    } catch (err) {
      el.querySelector("#boards .body").innerHTML = `<p class="bad">Could not load the boards: ${esc(err.message)}</p>`;
      return;
    }
    boardById.clear();
    for (const b of state.boards) boardById.set(b.serial, b);
    store.set("fleet", { boards: state.boards });
    renderBoards();
    renderBoardOptions();
  }

  let loadSeq = 0;
  async function loadRecordings() {
    /** @type {{board?: number, start?: string, end?: string, limit: number}} */
    const q = { limit: 1000 };
    if (state.board) q.board = Number(state.board);
    if (state.from) q.start = `${state.from}T00:00:00Z`;
    if (state.to) q.end = `${state.to}T23:59:59.999Z`;
    const seq = ++loadSeq;
    /** @type {Recording[]} */
    let rows;
    try {
      rows = await api.recordings(q);
    } catch (err) {
      recPanel.querySelector(".body").innerHTML = `<p class="bad">Could not load the recordings: ${esc(err.message)}</p>`;
      return;
    }
    if (seq !== loadSeq) return; // a newer filter's answer is on its way
    state.recordings = rows;
    store.set("fleet", { recordings: rows });
    renderRecordings();
  }

  boardSel.addEventListener("change", () => {
    state.board = boardSel.value;
    saveParams();
    renderTrips();
    loadRecordings();
  });
  fromIn.addEventListener("change", () => {
    state.from = fromIn.value;
    saveParams();
    loadRecordings();
  });
  toIn.addEventListener("change", () => {
    state.to = toIn.value;
    saveParams();
    loadRecordings();
  });
  recPanel.querySelector('button[name="reset"]').addEventListener("click", resetFilters);

  const reload = async () => {
    await loadBoards();
    await Promise.all([loadTrips(), loadRecordings()]);
  };
  // An upload finished, or a live recording closed: the lists change under us.
  const unsubscribe = store.subscribe("fleet", (now, old) => {
    if (now.changed !== old.changed) reload();
  });
  await reload();

  return {
    update() {},
    dispose: unsubscribe,
  };
}
