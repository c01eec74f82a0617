// Uploading dumps: one row per file with its upload bar, then the fusion job's stage and
// percent live until done, then what the parser found and links to the recordings.

import { api, uploadDump, errorMessage } from "./api.js";
import { esc, bytes, plural, utc, duration } from "./format.js";

/**
 * @typedef {import("./contract.js").Dump} Dump
 * @typedef {import("./contract.js").Job} Job
 * @typedef {import("./contract.js").Recording} Recording
 * @typedef {import("./contract.js").UploadResult} UploadResult
 * @typedef {import("./contract.js").ParseReport} ParseReport
 * @typedef {import("./contract.js").Salvage} Salvage
 */

const POLL_MS = 700;
const PARALLEL = 2; // uploads at once; the rest wait their turn

export class UploadManager {
  /** @param {HTMLElement} host @param {{onRecordingsChanged?: () => void}} [hooks] */
  constructor(host, { onRecordingsChanged } = {}) {
    this.host = host;
    this.onRecordingsChanged = onRecordingsChanged || (() => {});
    this.queue = [];
    this.running = 0;
    this.rows = [];
    host.innerHTML = `<div class="uploads-head"><h2>Uploads</h2>
      <button type="button" class="clear" title="Remove finished rows">Clear finished</button></div>
      <div class="upload-list"></div>`;
    this.list = host.querySelector(".upload-list");
    host.querySelector(".clear").addEventListener("click", () => this.clearFinished());
  }

  add(files) {
    for (const file of files) {
      const row = new UploadRow(file, this);
      this.rows.push(row);
      this.list.append(row.el);
      this.queue.push(row);
    }
    this.host.hidden = this.rows.length === 0;
    this.pump();
  }

  pump() {
    while (this.running < PARALLEL && this.queue.length) {
      const row = this.queue.shift();
      this.running += 1;
      row.run().finally(() => {
        this.running -= 1;
        this.pump();
      });
    }
  }

  clearFinished() {
    this.rows = this.rows.filter((r) => {
      if (r.finished) r.el.remove();
      return !r.finished;
    });
    this.host.hidden = this.rows.length === 0;
  }
}

class UploadRow {
  constructor(file, manager) {
    this.file = file;
    this.manager = manager;
    this.finished = false;
    this.el = document.createElement("div");
    this.el.className = "upload state-waiting";
    this.el.dataset.filename = file.name;
    this.el.innerHTML = `<div class="name" title="${esc(file.name)}">${esc(file.name)}<small>${bytes(file.size)}</small></div>
      <div class="bar"><span></span></div>
      <div class="status">waiting…</div>
      <div class="detail" hidden></div>`;
    this.bar = this.el.querySelector(".bar");
    this.fill = this.el.querySelector(".bar > span");
    this.status = this.el.querySelector(".status");
    this.detail = this.el.querySelector(".detail");
  }

  setState(state, text, fraction) {
    this.el.className = `upload state-${state}`;
    this.el.dataset.state = state;
    this.status.textContent = text;
    if (fraction != null) this.fill.style.width = `${Math.max(0, Math.min(1, fraction)) * 100}%`;
    this.bar.className = "bar" + ({ processing: " processing", done: " done", duplicate: " done", rejected: " bad", failed: " bad" }[state] || "");
  }

  showDetail(html) {
    this.detail.innerHTML = html;
    this.detail.hidden = false;
  }

  async run() {
    if (this.file.size === 0) {
      this.setState("rejected", "rejected", 1);
      this.showDetail(`<span class="bad">This file is empty (0 bytes). A flash dump is the board's whole memory image, about 4 MB.</span>`);
      this.finished = true;
      return;
    }
    this.setState("uploading", "uploading 0 %", 0);
    let answer;
    try {
      answer = await uploadDump(this.file, (f) => this.setState("uploading", `uploading ${Math.round(f * 100)} %`, f));
    } catch (err) {
      this.setState("failed", "upload failed", 1);
      this.showDetail(`<span class="bad">${esc(err.message)}. Nothing was stored; try again when the server is reachable.</span>`);
      this.finished = true;
      return;
    }
    const { status } = answer;
    if (status >= 400 || typeof answer.body !== "object" || !("dump" in answer.body)) {
      this.setState("rejected", "rejected", 1);
      const why = errorMessage(answer.body, `the server answered ${status}`);
      this.showDetail(`<span class="bad">Not accepted: ${esc(why)}</span>`);
      this.finished = true;
      return;
    }
    /** @type {UploadResult} */
    const body = answer.body;
    const dumpId = body.dump.id;
    this.dumpId = dumpId;
    this.el.dataset.dumpId = String(dumpId);
    if (body.duplicate) {
      await this.showDuplicate(body.dump);
      return;
    }
    this.setState("processing", "queued for processing", 0);
    const job = await this.follow(body.job.id);
    if (job.state === "failed") {
      this.setState("failed", "processing failed", 1);
      this.showDetail(`<span class="bad">The dump was stored as uploaded, but fusion failed: ${esc(job.error || "no message")}.</span>
        It can be reprocessed later; nothing was lost.`);
      this.finished = true;
      return;
    }
    await this.finish(dumpId, /** @type {Salvage} */ (body.salvage));
  }

  /**
   * Stage and percent until the job ends: server-sent events, polling if the stream fails.
   * @param {number} jobId
   * @returns {Promise<Job>}
   */
  follow(jobId) {
    return new Promise((resolve) => {
      let done = false;
      /** @param {Job} job */
      const update = (job) => {
        if (done || !job) return;
        const pct = Number(job.percent) || 0;
        if (job.state === "done" || job.state === "failed") {
          done = true;
          cleanup();
          resolve(job);
          return;
        }
        const stage = job.state === "queued" ? "queued for processing" : job.stage || job.state;
        this.setState("processing", `${stage} ${Math.round(pct)} %`, pct / 100);
      };
      let es = null;
      let timer = null;
      const poll = async () => {
        try {
          update(await api.job(jobId));
        } catch (_) {
          /* transient: keep polling */
        }
        if (!done) timer = setTimeout(poll, POLL_MS);
      };
      const cleanup = () => {
        if (es) es.close();
        if (timer) clearTimeout(timer);
      };
      es = new EventSource(api.jobEventsPath(jobId));
      es.addEventListener("job", (e) => {
        try {
          update(JSON.parse(/** @type {MessageEvent} */ (e).data));
        } catch (_) {
          /* a malformed event: the next one or the poll says where the job is */
        }
      });
      const fallBack = () => {
        // The stream ended or dropped: poll (also catches a final state the stream missed).
        if (es) es.close();
        es = null;
        if (!done && !timer) poll();
      };
      es.addEventListener("end", fallBack);
      es.onerror = fallBack;
    });
  }

  /** @param {number} dumpId @returns {Promise<Recording[]>} */
  async recordingsOf(dumpId) {
    try {
      return await api.recordings({ dump: dumpId, order: "oldest" }); // in the order recorded
    } catch (_) {
      return []; // the links are a convenience; the fleet list has the recordings too
    }
  }

  /** @param {number} dumpId @param {Salvage} [salvage] the upload's salvage report */
  async finish(dumpId, salvage) {
    /** @type {[Dump | null, Recording[]]} */
    const [dump, recs] = await Promise.all([api.dump(dumpId).catch(() => null), this.recordingsOf(dumpId)]);
    const report = /** @type {ParseReport} */ (dump?.parse_report ?? {});
    const lost = (salvage?.lost?.length || 0) > 0 || (report.records_dropped || 0) > 0 || (report.pages_corrupt || 0) > 0 || (report.pages_torn || 0) > 0;
    this.setState("done", lost ? "done, with damage" : "done", 1);
    this.el.dataset.damaged = String(lost);
    this.showDetail(`${reportHtml(report, recs, salvage)}${tripLink(dumpId, recs)}${recordingLinks(recs)}`);
    this.finished = true;
    this.manager.onRecordingsChanged();
  }

  /** @param {Dump} dump the stored dump these bytes already are */
  async showDuplicate(dump) {
    const recs = await this.recordingsOf(dump.id);
    this.setState("duplicate", "already uploaded", 1);
    const when = dump.received_at ? ` on ${esc(utc(dump.received_at))}` : "";
    const name = dump.filename && dump.filename !== this.file.name ? ` (as ${esc(dump.filename)})` : "";
    this.showDetail(`This exact file is already there: dump ${esc(dump.id)}, received${when}${name}. Nothing new was stored.
      ${tripLink(dump.id, recs)}${recordingLinks(recs)}`);
    this.finished = true;
  }
}

/**
 * The parse report in words: segments, records, pages, damage, warnings. `salvage.lost` (the
 * server's sentences: a truncated image, a cut segment, pages and records lost) is the damage.
 * @param {ParseReport} r @param {Recording[]} recs @param {Salvage} [salvage]
 */
export function reportHtml(r, recs, salvage) {
  const rows = [];
  rows.push(["segments", String(r.n_segments ?? recs.length)]);
  if (r.records_salvaged != null) rows.push(["records read", String(r.records_salvaged)]);
  if (r.pages_total != null) rows.push(["flash pages", `${r.pages_valid ?? "?"} valid of ${r.pages_total}, ${r.pages_erased ?? 0} erased`]);
  const bad = [];
  if (r.pages_corrupt) bad.push(plural(r.pages_corrupt, "corrupt page"));
  if (r.pages_torn) bad.push(plural(r.pages_torn, "torn page"));
  if (r.pages_duplicate) bad.push(plural(r.pages_duplicate, "duplicate page"));
  if (r.records_dropped) bad.push(plural(r.records_dropped, "record") + " lost");
  if (r.gaps && r.gaps.length) bad.push(plural(r.gaps.length, "gap"));
  if (r.wrapped) bad.push("the circular buffer had wrapped: the oldest data was overwritten on the board");
  const lost = salvage?.lost || [];
  const damage = lost.length
    ? `<ul class="warn lost">${lost.map((line) => `<li>${esc(line)}</li>`).join("")}</ul>`
    : bad.length ? `<span class="warn">${esc(bad.join(", "))}</span>` : `<span class="ok">none</span>`;
  rows.push(["damage", damage]);
  const warnings = (r.warnings || []).map((w) => `<li>${esc(w)}</li>`).join("");
  if (warnings) rows.push(["parser notes", `<ul class="muted notes">${warnings}</ul>`]);
  return `<dl class="report-list">${rows.map(([k, v]) => `<dt>${k}</dt><dd>${v}</dd>`).join("")}</dl>`;
}

/** The dump's trip page (all its segments on one map, the events). @param {number} dumpId @param {Recording[]} recs */
function tripLink(dumpId, recs) {
  if (!recs.length) return "";
  return `<div class="open-links"><a href="#/dumps/${dumpId}/trip" data-trip="${dumpId}"><b>Trip</b>: every segment on one map, legs, stops and events</a></div>`;
}

/** A link per recording that says which is which: trigger, start time and duration, in the
 * order recorded. @param {Recording[]} recs */
function recordingLinks(recs) {
  if (!recs.length) return "";
  const links = recs
    .slice(0, 12)
    .map((r) => {
      const when = r.start_utc_ms > 0 ? utc(r.start_utc_ms) : `segment ${r.segment_index} (no clock)`;
      return `<a href="#/recordings/${r.id}" data-recording="${r.id}">${esc(r.trigger)} · ${esc(when)} · ${esc(duration(r.duration_s))}</a>`;
    })
    .join(" · ");
  const more = recs.length > 12 ? ` and ${recs.length - 12} more in the list below` : "";
  return `<div class="open-links">Open: ${links}${more}</div>`;
}
