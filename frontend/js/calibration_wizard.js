// The calibration wizard on the live page: "Calibrate" opens a guided session on the connected
// board. The session's state lives on the server (backend/usecases/calibration_wizard.py); this
// module only shows it, polling GET /api/live/sessions/{id}/calibration: the step asked for, the
// board's orientation (a 3D cube turned by the measured up direction, the side to set down
// highlighted, and a bubble level), what the board
// does wrong, the faces and turns ticked off, the field sphere's coverage during the tumble, then
// the fit's verdict against the previous calibration, with Accept and Cancel.

import { api } from "./api.js";
import { esc, num } from "./format.js";
import { cubeMarkup, poseCube } from "./orientation_cube.js";

/**
 * @typedef {import("../types/openapi").components["schemas"]["WizardState"]} WizardState
 * @typedef {import("../types/openapi").components["schemas"]["WizardStep"]} WizardStep
 */

const POLL_MS = 400;

/** "x_up" -> "+X" (the axis that points up) @param {string} face */
const upLabel = (face) => (face.endsWith("_up") ? "+" : "−") + face[0].toUpperCase();
/** "x_up" -> "−X" (the face that lies down) @param {string} face */
const downLabel = (face) => (face.endsWith("_up") ? "−" : "+") + face[0].toUpperCase();

/** @param {WizardStep} step */
function stepName(step) {
  if (step.kind === "face") return `${upLabel(step.target)} up`;
  if (step.kind === "turn") return `turn about ${step.target.toUpperCase()}`;
  return "tumble";
}

/** @param {WizardState} w */
function instruction(w) {
  const step = w.guide.step;
  if (!step) return "All parts are in.";
  if (step.kind === "face") {
    return `Set the board down on its ${downLabel(step.target)} face (${upLabel(step.target)} pointing up) and let go.`;
  }
  if (step.kind === "turn") {
    const axis = step.target.toUpperCase();
    if (w.guide.turn_phase === "turning") return `Turning about ${axis}… finish the whole turn, then hold it still.`;
    if (w.guide.turn_phase === "ready") return `Now turn the board once (360°) about its ${axis} axis, then hold it still.`;
    return `Hold the board still on any face, then turn it once about its ${axis} axis.`;
  }
  return "Tumble the board slowly through every direction (turn it over, on its edges and corners), then set it down.";
}

const TEMPLATE = `
  <div class="wizard-head">
    <h3 id="wz-title">Calibration</h3>
    <button id="wz-cancel" type="button" data-testid="wizard-cancel">Cancel</button>
    <button id="wz-close" type="button" hidden>Close</button>
  </div>
  <ol id="wz-steps" class="wizard-steps" data-testid="wizard-steps"></ol>
  <p id="wz-instruction" class="wizard-instruction" data-testid="wizard-instruction"></p>
  <p id="wz-message" class="bad wizard-message" role="alert" data-testid="wizard-message" hidden></p>
  <div class="wizard-body">
    <div class="wizard-orientation" aria-label="the board's orientation">
      <div id="wz-cube-box" class="wizard-cube" data-testid="wizard-faces">${cubeMarkup()}</div>
      <canvas id="wz-level" width="140" height="140" aria-label="bubble level: the measured up direction"></canvas>
      <div class="wizard-hold"><span id="wz-hold-bar"></span></div>
      <span id="wz-orientation-text" class="muted" data-testid="wizard-orientation"></span>
    </div>
    <div id="wz-sphere-box" class="wizard-sphere" hidden>
      <canvas id="wz-sphere" width="300" height="150" aria-label="magnetometer coverage of the field sphere"></canvas>
      <span id="wz-coverage" data-testid="wizard-coverage"></span>
    </div>
  </div>
  <div id="wz-verdict" class="wizard-verdict" data-testid="wizard-verdict" hidden></div>
  <div class="wizard-actions">
    <button id="wz-accept" type="button" class="primary" data-testid="wizard-accept" hidden>Accept and install</button>
    <button id="wz-again" type="button" hidden data-testid="wizard-again">Start again</button>
  </div>
  <p id="wz-result" class="ok" data-testid="wizard-result" hidden></p>
`;

/**
 * The wizard's panel in `host`, for the session `sessionId()` names.
 * @param {HTMLElement} host
 * @param {() => string | null} sessionId
 * @param {(text: string) => void} showError
 */
export function mountWizard(host, sessionId, showError) {
  host.innerHTML = TEMPLATE;
  /** @param {string} id @returns {any} */
  const $ = (id) => host.querySelector("#" + id);
  /** @type {WizardState | null} */
  let last = null;
  let timer = 0;
  let open = false;

  async function poll() {
    const id = sessionId();
    if (!open || !id) return;
    try {
      render(await api.live.wizard.state(id));
    } catch (e) {
      showError(e instanceof Error ? e.message : String(e));
    }
    if (open && last && (last.state === "running" || last.state === "fitting")) timer = window.setTimeout(poll, POLL_MS);
  }

  /** @param {WizardState} w */
  function render(w) {
    last = w;
    host.dataset.state = w.state;
    $("wz-title").textContent = `Calibrating board ${w.board_serial}`;
    const cur = w.guide.step_index;
    $("wz-steps").innerHTML = w.guide.steps
      .map((s, i) => `<li class="${s.done ? "done" : i === cur ? "current" : ""}" data-step="${i}">${s.done ? "✓ " : ""}${esc(stepName(s))}</li>`)
      .join("");
    const running = w.state === "running";
    $("wz-instruction").textContent =
      w.state === "running" ? instruction(w)
        : w.state === "fitting" ? "All parts are in: fitting (the same fit as mrec calibrate)…"
          : w.state === "ready" ? "The fit is ready: check it, then accept it to install it as the board's new calibration."
            : "";
    const msg = running ? w.guide.message : w.reason;
    $("wz-message").hidden = !msg;
    $("wz-message").textContent = msg || "";
    renderOrientation(w);
    drawLevel(w);
    const tumbling = w.guide.step?.kind === "tumble" || w.guide.steps[w.guide.steps.length - 1].done;
    $("wz-sphere-box").hidden = !tumbling;
    if (tumbling) drawSphere(w);
    $("wz-cancel").hidden = !(running || w.state === "fitting" || w.state === "ready");
    $("wz-close").hidden = !$("wz-cancel").hidden;
    $("wz-accept").hidden = w.state !== "ready";
    $("wz-again").hidden = !(w.state === "failed" || w.state === "cancelled");
    renderVerdict(w);
    const res = $("wz-result");
    res.hidden = !w.installed;
    if (w.installed) {
      res.innerHTML = `Installed as version ${w.installed.version}; ${w.installed.job_ids.length} dump(s) queued for reprocessing. ` +
        `<a href="#/boards/${w.board_serial}">Open the board's page</a>`;
    }
  }

  /** The cube turned to the board's measured up direction, the side to set down marked. @param {WizardState} w */
  function renderOrientation(w) {
    const step = w.guide.step;
    const target = step?.kind === "face" ? step.target : null;
    const done = new Set(w.guide.steps.filter((s) => s.kind === "face" && s.done).map((s) => s.target));
    poseCube(host.querySelector(".cube"), { up: w.guide.up, target, now: w.guide.face_now, done });
    const now = w.guide.face_now;
    $("wz-orientation-text").textContent = now
      ? `now: ${upLabel(now)} up (${downLabel(now)} face down), ${num(w.guide.tilt_deg, 1)}° ${target ? "from the asked face" : "from level"}${w.guide.still ? ", still" : ", moving"}`
      : "";
    const frac = Math.min(1, w.guide.hold_s / w.guide.hold_needed_s);
    const bar = $("wz-hold-bar");
    bar.style.width = `${Math.round(frac * 100)}%`; // CSSOM, not markup: the CSP allows it
  }

  /** A bubble level: the measured up direction seen from above the asked face. @param {WizardState} w */
  function drawLevel(w) {
    const cv = /** @type {HTMLCanvasElement} */ ($("wz-level"));
    const ctx = cv.getContext("2d");
    if (!ctx) return;
    const r = cv.width / 2 - 6;
    ctx.clearRect(0, 0, cv.width, cv.height);
    ctx.strokeStyle = "#8a94a6";
    for (const deg of [8, 45, 90]) {
      ctx.beginPath();
      ctx.arc(cv.width / 2, cv.height / 2, (r * deg) / 90, 0, 2 * Math.PI);
      ctx.stroke();
    }
    const up = w.guide.up;
    const step = w.guide.step;
    const face = step?.kind === "face" ? step.target : w.guide.face_now;
    if (!up || !face) return;
    const k = "xyz".indexOf(face[0]);
    const sign = face.endsWith("_up") ? 1 : -1;
    const others = [0, 1, 2].filter((i) => i !== k);
    const tilt = Math.acos(Math.max(-1, Math.min(1, sign * up[k]))); // rad from the asked face's axis
    const h = Math.hypot(up[others[0]], up[others[1]]) || 1;
    const d = (Math.min(tilt, Math.PI / 2) / (Math.PI / 2)) * r;
    const x = cv.width / 2 + (d * up[others[0]]) / h;
    const y = cv.height / 2 - (d * up[others[1]]) / h;
    ctx.fillStyle = w.guide.problem ? "#d9534f" : "#2f9e44";
    ctx.beginPath();
    ctx.arc(x, y, 7, 0, 2 * Math.PI);
    ctx.fill();
  }

  /** The field sphere, two hemispheres seen from +Z and from −Z; a dot per direction, filled once reached. @param {WizardState} w */
  function drawSphere(w) {
    const cv = /** @type {HTMLCanvasElement} */ ($("wz-sphere"));
    const ctx = cv.getContext("2d");
    if (!ctx) return;
    const cov = w.guide.coverage;
    const r = cv.height / 2 - 8;
    ctx.clearRect(0, 0, cv.width, cv.height);
    [cv.width / 4, (3 * cv.width) / 4].forEach((cx, half) => {
      ctx.strokeStyle = "#8a94a6";
      ctx.beginPath();
      ctx.arc(cx, cv.height / 2, r, 0, 2 * Math.PI);
      ctx.stroke();
      cov.bins.forEach((b, i) => {
        if ((half === 0 && b[2] < 0) || (half === 1 && b[2] >= 0)) return;
        const x = cx + b[0] * r * 0.9 * (half === 0 ? 1 : -1);
        const y = cv.height / 2 - b[1] * r * 0.9;
        ctx.beginPath();
        ctx.arc(x, y, 6, 0, 2 * Math.PI);
        ctx.fillStyle = cov.counts[i] >= 2 ? "#2f9e44" : "#e9ecef";
        ctx.fill();
        ctx.stroke();
      });
    });
    $("wz-coverage").textContent = `${Math.round(cov.fraction * 100)} % of the field sphere (needs ${Math.round(cov.needed * 100)} %)`;
  }

  /** @param {WizardState} w */
  function renderVerdict(w) {
    const box = $("wz-verdict");
    const v = w.verdict;
    box.hidden = !v;
    if (!v) return;
    const ch = v.against.changes;
    const against = v.against.version == null ? "the datasheet's nominal values (never calibrated)" : `version ${v.against.version}`;
    /** @param {string} p @param {number} digits */
    const change = (p, digits) => `J by ${num(ch[p].J_max_change, 5)}, E by ${num(ch[p].E_max_change, digits)} ${esc(ch[p].E_unit)}`;
    box.innerHTML = `
      <p class="${v.ok ? "ok" : "bad"}"><b>${esc(v.verdict)}</b></p>
      <table class="data wizard-parts">
        <thead><tr><th>part</th><th>verdict</th><th>residual</th><th>change against ${esc(against)}</th></tr></thead>
        <tbody>
          <tr data-part="acc"><td>accelerometer</td><td>${esc(v.parts.acc.verdict)}</td><td>${num(v.parts.acc.residual_max_deg, 3)} °</td><td>${change("acc", 4)}</td></tr>
          <tr data-part="gyro"><td>gyro</td><td>${esc(v.parts.gyro.verdict)}</td><td>${num(v.parts.gyro.residual_max_deg, 3)} °</td><td>${change("gyro", 5)}</td></tr>
          <tr data-part="mag"><td>magnetometer</td><td>${esc(v.parts.mag.verdict || "not fitted")}</td><td>${v.parts.mag.residual_rms_ut == null ? "—" : num(v.parts.mag.residual_rms_ut, 2) + " µT rms"}</td><td>${change("mag", 2)}</td></tr>
        </tbody>
      </table>`;
  }

  /** @param {() => Promise<WizardState>} call */
  async function act(call) {
    try {
      render(await call());
    } catch (e) {
      showError(e instanceof Error ? e.message : String(e));
    }
  }

  async function start() {
    const id = sessionId();
    if (!id) return;
    host.hidden = false;
    open = true;
    clearTimeout(timer);
    try {
      render(await api.live.wizard.start(id));
    } catch (e) {
      open = false;
      host.hidden = true;
      showError(e instanceof Error ? e.message : String(e));
      return;
    }
    timer = window.setTimeout(poll, POLL_MS);
  }

  $("wz-cancel").addEventListener("click", () => act(() => api.live.wizard.cancel(/** @type {string} */ (sessionId()))));
  $("wz-accept").addEventListener("click", () => act(() => api.live.wizard.accept(/** @type {string} */ (sessionId()))));
  $("wz-again").addEventListener("click", start);
  $("wz-close").addEventListener("click", () => {
    open = false;
    host.hidden = true;
  });

  return {
    start,
    get state() { return last; },
    dispose() {
      open = false;
      clearTimeout(timer);
    },
  };
}
