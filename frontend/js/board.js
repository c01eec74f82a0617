// A board's page (#/boards/{serial}): its name and notes (editable), whether a calibration is due,
// its calibration history with each version's fit figures, the drift of the accelerometer's
// scales and biases across versions, installing a calibration file, rolling back to an earlier
// version, comparing two versions, and the board's dumps and recordings.

import uPlot from "../vendor/uplot/uPlot.esm.js";
import { api, ApiError } from "./api.js";
import { boardLabel } from "./fleet.js";
import { esc, num, utc, duration } from "./format.js";
import { may } from "./roles.js";

/**
 * @typedef {import("./contract.js").Board} Board
 * @typedef {import("../types/openapi").components["schemas"]["HistoryOut"]} History
 * @typedef {import("../types/openapi").components["schemas"]["VersionOut"]} Version
 * @typedef {import("../types/openapi").components["schemas"]["ComparisonOut"]} Comparison
 */

const STATUS_WORDS = {
  never: ["bad", "never calibrated: nominal datasheet values (uncalibrated data)"],
  due: ["warn", "calibration due"],
  ok: ["ok", "calibrated"],
};

/** @param {number | null | undefined} v @param {number} digits @param {string} unit */
const fig = (v, digits, unit) => (v == null ? "—" : `${num(v, digits)} ${unit}`);

/** @param {Version} v */
function diag(v) {
  const J = v.parts.acc?.J;
  return J ? J.map((row, i) => num(row[i], 5)).join(", ") : "—";
}

/** @param {History} h */
function statusBadge(h) {
  const [cls, words] = STATUS_WORDS[h.status.state];
  const when =
    h.status.state === "never"
      ? ""
      : ` · v${h.versions.find((v) => v.current)?.version ?? "?"} of ${utc(h.status.calibrated_at, false)}, due ${utc(h.status.due_at, false)}`;
  return `<span class="badge ${cls}" data-testid="calibration-status">${esc(words)}</span><span class="muted">${esc(when)}</span>`;
}

/** @param {History} h */
function historyTable(h) {
  if (!h.versions.length) {
    return `<div class="empty"><p>No calibration installed: fusion uses the parts' datasheet values. Make one with
      <code>mrec calibrate</code> from a six-position cube session, then install its file here.</p></div>`;
  }
  return `<div class="table-scroll"><table class="data" id="calibration-table"><thead><tr>
      <th>compare</th><th>version</th><th>installed</th><th>note</th><th>acc residual max</th><th>acc face error max</th>
      <th>gyro residual max</th><th>mag rms</th><th>acc J diagonal</th><th>acc E (m/s²)</th><th></th></tr></thead>
    <tbody>${h.versions
      .slice()
      .reverse()
      .map(
        (v) => `<tr data-version="${v.version}"${v.current ? ' class="current"' : ""}>
        <td><input type="checkbox" name="compare" value="${v.version}" aria-label="compare version ${v.version}"></td>
        <td><b>v${v.version}</b>${v.current ? ' <span class="badge ok">current</span>' : ""}</td>
        <td>${esc(utc(v.created_at))}</td><td>${esc(v.note)}</td>
        <td>${fig(v.fit.acc_residual_max_deg, 3, "°")}</td><td>${fig(v.fit.acc_face_error_max_deg, 3, "°")}</td>
        <td>${fig(v.fit.gyro_residual_max_deg, 2, "°")}</td><td>${fig(v.fit.mag_residual_rms_ut, 2, "µT")}</td>
        <td class="num">${diag(v)}</td><td class="num">${v.parts.acc?.E ? v.parts.acc.E.map((e) => num(e, 4)).join(", ") : "—"}</td>
        <td>${v.current ? "" : `<button type="button" class="roll-back" data-version="${v.version}">Roll back to v${v.version}</button>`}</td>
      </tr>`,
      )
      .join("")}</tbody></table></div>`;
}

/** @param {Comparison} c */
function comparisonHtml(c) {
  const units = { acc: "m/s²", gyro: "rad/s", mag: "µT" };
  const rows = /** @type {("acc" | "gyro" | "mag")[]} */ (["acc", "gyro", "mag"])
    .map((p) => {
      const d = c.parts[p];
      return d
        ? `<tr><td>${p}</td><td class="num">${num(d.J_max_change, 6)}</td><td class="num">${d.E_change
            .map((e) => num(e, 5))
            .join(", ")} ${units[p]}</td></tr>`
        : "";
    })
    .join("");
  return `<h3>v${c.a} → v${c.b}</h3><table class="data" id="comparison"><thead><tr><th>part</th><th>largest change of J</th><th>change of E</th></tr></thead>
    <tbody>${rows}</tbody></table>
    <p class="muted">Fit: accelerometer residual ${fig(c.fit_a.acc_residual_max_deg, 3, "°")} → ${fig(c.fit_b.acc_residual_max_deg, 3, "°")},
    magnetometer ${fig(c.fit_a.mag_residual_rms_ut, 2, "µT")} → ${fig(c.fit_b.mag_residual_rms_ut, 2, "µT")}.</p>`;
}

/**
 * The drift of the accelerometer's scales (J diagonal) and biases (E) across versions.
 * @param {HTMLElement} host @param {History} h
 */
function driftCharts(host, h) {
  host.replaceChildren();
  const versions = h.versions.filter((v) => v.parts.acc?.J && v.parts.acc?.E);
  if (versions.length < 2) {
    host.innerHTML = `<p class="muted">The drift charts need two calibrations or more.</p>`;
    return [];
  }
  const x = versions.map((v) => v.version);
  const axes = ["x", "y", "z"];
  const width = Math.max(320, Math.min(560, host.clientWidth || 560));
  const make = (/** @type {string} */ label, /** @type {(v: Version, i: number) => number} */ get, /** @type {string} */ id) => {
    const div = document.createElement("div");
    div.dataset.testid = id;
    host.append(div);
    return new uPlot(
      {
        width,
        height: 180,
        title: label,
        scales: { x: { time: false } },
        axes: [{ label: "calibration version", incrs: [1] }, { size: 70 }],
        series: [{}, ...axes.map((a, i) => ({ label: a, stroke: ["#1f5fa8", "#c0282d", "#0f7d6e"][i], dash: [[], [6, 3], [2, 2]][i], points: { show: true } }))],
      },
      /** @type {uPlot.AlignedData} */ ([x, ...axes.map((_, i) => versions.map((v) => get(v, i)))]),
      div,
    );
  };
  return [
    make("accelerometer scale (J diagonal)", (v, i) => /** @type {number[][]} */ (v.parts.acc.J)[i][i], "drift-scale"),
    make("accelerometer bias E (m/s²)", (v, i) => /** @type {number[]} */ (v.parts.acc.E)[i], "drift-bias"),
  ];
}

/** @type {import("./app.js").Mount} */
export async function mount(el, route) {
  const serial = Number(route.match[1]);
  /** @type {uPlot[]} */
  let charts = [];
  el.innerHTML = `<div class="empty"><p>Loading board ${serial}…</p></div>`;
  /** @type {Board} */
  let board;
  try {
    board = await api.board(serial);
  } catch (err) {
    if (err instanceof ApiError && err.status === 404) {
      el.innerHTML = `<div class="empty"><h2>No board ${esc(serial)}</h2><p>Boards appear when their first dump arrives or they are connected live.</p><div class="actions"><a href="#/">Fleet overview</a></div></div>`;
      return { dispose() {} };
    }
    throw err;
  }
  el.innerHTML = `<section class="panel" id="board-head"><div class="panel-head"><h2>${esc(boardLabel(board))}</h2><span class="status"></span></div>
      <form id="board-edit" class="body"><label>Name <input name="name" maxlength="80" value="${esc(board.name || "")}"></label>
        <label>Notes <textarea name="notes" maxlength="4000" rows="2">${esc(board.notes || "")}</textarea></label>
        <button type="submit">Save</button> <span class="muted saved" role="status"></span></form></section>
    <section class="panel" id="calibrations"><div class="panel-head"><h2>Calibration history</h2>
        <label class="button">Install a calibration file… <input type="file" accept=".json,application/json" id="calibration-file" hidden></label></div>
      <p class="muted install-status" role="status"></p><div class="body"></div><div class="compare"></div></section>
    <section class="panel" id="drift"><div class="panel-head"><h2>Drift across versions</h2></div><div class="body"></div></section>
    <section class="panel" id="board-recordings"><div class="panel-head"><h2>Dumps and recordings</h2></div><div class="body">Loading…</div></section>`;

  // editing a board is an admin's, installing a calibration an operator's, in the board's fleet
  /** @type {HTMLElement} */ (el.querySelector("#board-edit")).hidden = !may("board.edit", board.fleet_id);
  const calibrates = may("board.calibrate", board.fleet_id);
  /** @type {HTMLElement} */ (el.querySelector("#calibrations label.button")).hidden = !calibrates;
  if (!calibrates) el.querySelector("#calibrations")?.classList.add("read-only");
  const status = /** @type {HTMLElement} */ (el.querySelector("#board-head .status"));
  const calBody = /** @type {HTMLElement} */ (el.querySelector("#calibrations .body"));
  const compareHost = /** @type {HTMLElement} */ (el.querySelector("#calibrations .compare"));
  const installStatus = /** @type {HTMLElement} */ (el.querySelector(".install-status"));

  async function showHistory() {
    const h = await api.calibrationHistory(serial);
    status.innerHTML = statusBadge(h);
    calBody.innerHTML = historyTable(h);
    charts.forEach((c) => c.destroy());
    charts = driftCharts(/** @type {HTMLElement} */ (el.querySelector("#drift .body")), h);
    calBody.querySelectorAll("button.roll-back").forEach((b) =>
      b.addEventListener("click", async () => {
        const v = Number(/** @type {HTMLElement} */ (b).dataset.version);
        if (!confirm(`Make version ${v} current again? It is installed as a new version and the board's dumps are reprocessed.`)) return;
        try {
          const res = await api.rollBackCalibration(serial, v);
          installStatus.textContent = `Version ${v} is current again as v${res.calibration.version}; ${res.reprocess_job_ids.length} dump(s) queued for reprocessing.`;
          await showHistory();
        } catch (err) {
          installStatus.textContent = `Roll back failed: ${err.message}`;
        }
      }),
    );
    calBody.querySelectorAll('input[name="compare"]').forEach((box) =>
      box.addEventListener("change", async () => {
        const picked = [...calBody.querySelectorAll('input[name="compare"]:checked')].map((b) => Number(/** @type {HTMLInputElement} */ (b).value)).sort((a, b) => a - b);
        if (picked.length !== 2) {
          compareHost.innerHTML = picked.length > 2 ? `<p class="muted">Pick two versions to compare.</p>` : "";
          return;
        }
        compareHost.innerHTML = comparisonHtml(await api.compareCalibrations(serial, picked[0], picked[1]));
      }),
    );
  }

  el.querySelector("#calibration-file").addEventListener("change", async (e) => {
    const input = /** @type {HTMLInputElement} */ (e.target);
    const file = input.files?.[0];
    input.value = "";
    if (!file) return;
    let doc;
    try {
      doc = JSON.parse(await file.text());
    } catch {
      installStatus.textContent = `${file.name} is not a JSON calibration file (mrec calibrate --out writes one).`;
      return;
    }
    try {
      const res = await api.installCalibration(serial, doc);
      installStatus.textContent = `${file.name} installed as v${res.calibration.version}; ${res.reprocess_job_ids.length} dump(s) queued for reprocessing.`;
      await showHistory();
    } catch (err) {
      installStatus.textContent = `${file.name} was not installed: ${err.message}`;
    }
  });

  el.querySelector("#board-edit").addEventListener("submit", async (e) => {
    e.preventDefault();
    const form = /** @type {HTMLFormElement} */ (e.target);
    const saved = /** @type {HTMLElement} */ (form.querySelector(".saved"));
    const name = /** @type {HTMLInputElement} */ (form.elements.namedItem("name")).value.trim();
    const notes = /** @type {HTMLTextAreaElement} */ (form.elements.namedItem("notes")).value;
    try {
      board = await api.editBoard(serial, { ...(name ? { name } : {}), notes, clear_transport_profile: false });
      saved.textContent = "Saved.";
      /** @type {HTMLElement} */ (el.querySelector("#board-head h2")).textContent = boardLabel(board);
    } catch (err) {
      saved.textContent = `Not saved: ${err.message}`;
    }
  });

  const recs = await api.recordings({ board: serial, order: "newest", limit: 200 });
  const recBody = /** @type {HTMLElement} */ (el.querySelector("#board-recordings .body"));
  recBody.innerHTML = recs.length
    ? `<div class="table-scroll"><table class="data" id="board-recordings-table"><thead><tr><th>recording</th><th>dump</th><th>trigger</th><th>start</th><th>duration</th><th>calibration</th></tr></thead><tbody>${recs
        .map(
          (r) => `<tr><td><a href="#/recordings/${r.id}">recording ${r.id}</a></td>
          <td>${r.dump_id != null ? `dump ${r.dump_id}` : "live"}</td><td>${esc(r.trigger)}</td>
          <td>${esc(utc(r.start_utc))}</td><td>${esc(duration(r.duration_s))}</td>
          <td>${r.calibration_id != null ? `calibration ${r.calibration_id}` : '<span class="badge bad">uncalibrated</span>'}</td></tr>`,
        )
        .join("")}</tbody></table></div>`
    : `<p class="muted">No recordings yet.</p>`;
  await showHistory();
  return {
    dispose() {
      charts.forEach((c) => c.destroy());
    },
  };
}
