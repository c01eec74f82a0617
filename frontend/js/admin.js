// The admin page (#/admin): for the fleets one administers, their members and roles, the API
// tokens (made here, shown once, revocable), the share links (revocable) and the audit log.
// The server decides who may do what (docs/security.md); this page only shows its answers.

import { api } from "./api.js";
import { esc, utc } from "./format.js";
import { store } from "./store.js";

const ROLES = ["viewer", "operator", "admin"];

/** @param {string} selected */
function roleOptions(selected) {
  return ROLES.map((r) => `<option value="${r}"${r === selected ? " selected" : ""}>${r}</option>`).join("");
}

/** @param {HTMLElement} el */
export async function mount(el) {
  const me = store.get().user;
  const fleets = (me?.fleets || []).filter((f) => f.role === "admin");
  if (!fleets.length) {
    el.innerHTML = `<div class="empty"><h2>Administration is for fleet admins</h2>
      <p>You are not an admin of any fleet. An admin adds members, makes API tokens and reads the audit log.</p>
      <div class="actions"><a href="#/">Fleet overview</a></div></div>`;
    return { dispose() {} };
  }
  el.innerHTML = `<section class="panel" id="members"><div class="panel-head"><h2>Members</h2></div><div class="body">Loading…</div></section>
    <section class="panel" id="tokens"><div class="panel-head"><h2>API tokens</h2></div><div class="body">Loading…</div></section>
    <section class="panel" id="shares"><div class="panel-head"><h2>Share links</h2></div><div class="body">Loading…</div></section>
    <section class="panel" id="audit"><div class="panel-head"><h2>Audit log</h2></div><div class="body">Loading…</div></section>`;
  let disposed = false;
  /** @param {string} id @param {unknown} err */
  const fail = (id, err) => {
    el.querySelector(`#${id} .body`).innerHTML = `<p class="bad">${esc(/** @type {Error} */ (err).message)}</p>`;
  };

  async function renderMembers() {
    const body = el.querySelector("#members .body");
    const intervals = new Map((await api.fleets()).map((f) => [f.id, f]));
    const parts = await Promise.all(
      fleets.map(async (f) => {
        const members = await api.members(f.id);
        const own = intervals.get(f.id);
        const days = own ? Math.round(own.calibration_interval_days) : 365;
        const interval = `<form class="inline-form" data-interval="${f.id}" data-testid="calibration-interval">
            <label>Calibration due every <input name="days" type="number" min="1" max="3650" step="1" required value="${days}"> days</label>
            <button type="submit">Save</button>${own?.calibration_interval_set ? `<button type="button" data-default>Use the default</button>` : `<span class="muted">(the default)</span>`}</form>`;
        return `<h3>${esc(f.name)}</h3>${interval}<table class="data" data-fleet="${f.id}"><thead><tr><th>User</th><th>Role</th><th></th></tr></thead>
          <tbody>${members
            .map(
              (m) => `<tr data-name="${esc(m.name)}"><td>${esc(m.name)}</td>
              <td><select data-role>${roleOptions(m.role)}</select></td>
              <td><button type="button" data-remove>Remove</button></td></tr>`,
            )
            .join("")}</tbody></table>
          <form class="inline-form" data-add="${f.id}"><label>User <input name="name" required maxlength="80" placeholder="name"></label>
            <label>Role <select name="role">${roleOptions("viewer")}</select></label><button type="submit">Add to ${esc(f.name)}</button></form>`;
      }),
    );
    if (disposed) return;
    body.innerHTML = parts.join("") + `<p class="muted">People get an account from whoever runs mrec: <code>mrec users add NAME</code>.</p><p class="bad" data-error hidden></p>`;
    const error = /** @type {HTMLElement} */ (body.querySelector("[data-error]"));
    /** @param {Promise<unknown>} p */
    const act = (p) =>
      p.then(() => Promise.all([renderMembers(), renderAudit()]), (err) => {
        error.textContent = err.message;
        error.hidden = false;
      });
    body.querySelectorAll("table[data-fleet]").forEach((table) => {
      const fleetId = Number(/** @type {HTMLElement} */ (table).dataset.fleet);
      table.querySelectorAll("tr[data-name]").forEach((tr) => {
        const name = /** @type {HTMLElement} */ (tr).dataset.name;
        const select = /** @type {HTMLSelectElement} */ (tr.querySelector("[data-role]"));
        select.addEventListener("change", () => act(api.setMember(fleetId, name, /** @type {any} */ (select.value))));
        tr.querySelector("[data-remove]").addEventListener("click", () => act(api.removeMember(fleetId, name)));
      });
    });
    body.querySelectorAll("form[data-interval]").forEach((form) => {
      const fleetId = Number(/** @type {HTMLElement} */ (form).dataset.interval);
      form.addEventListener("submit", (e) => {
        e.preventDefault();
        act(api.setCalibrationInterval(fleetId, Number(new FormData(/** @type {HTMLFormElement} */ (form)).get("days"))));
      });
      form.querySelector("[data-default]")?.addEventListener("click", () => act(api.setCalibrationInterval(fleetId, null)));
    });
    body.querySelectorAll("form[data-add]").forEach((form) =>
      form.addEventListener("submit", (e) => {
        e.preventDefault();
        const data = new FormData(/** @type {HTMLFormElement} */ (form));
        const fleetId = Number(/** @type {HTMLElement} */ (form).dataset.add);
        act(api.setMember(fleetId, String(data.get("name")).trim(), /** @type {any} */ (data.get("role"))));
      }),
    );
  }

  async function renderTokens(/** @type {string} */ shown = "") {
    const body = el.querySelector("#tokens .body");
    const tokens = await api.tokens();
    if (disposed) return;
    body.innerHTML = `${shown}<table class="data" id="tokens-table"><thead><tr><th>Name</th><th>Fleet</th><th>Role</th><th>Made by</th><th>Last used</th><th></th></tr></thead>
      <tbody>${tokens
        .map(
          (t) => `<tr data-token="${t.id}"><td>${esc(t.name)}</td><td>${esc(t.fleet)}</td><td>${esc(t.role)}</td><td>${esc(t.created_by)}</td>
          <td>${t.last_used_at ? esc(utc(t.last_used_at)) : "never"}</td>
          <td>${t.revoked_at ? `revoked ${esc(utc(t.revoked_at))}` : `<button type="button" data-revoke>Revoke</button>`}</td></tr>`,
        )
        .join("") || `<tr><td colspan="6" class="muted">No API tokens yet.</td></tr>`}</tbody></table>
      <form class="inline-form" id="token-form"><label>Name <input name="name" required maxlength="80" placeholder="ingest station 7"></label>
        <label>Fleet <select name="fleet">${fleets.map((f) => `<option value="${f.id}">${esc(f.name)}</option>`).join("")}</select></label>
        <label>Role <select name="role">${roleOptions("operator")}</select></label><button type="submit">Make a token</button></form>`;
    body.querySelectorAll("tr[data-token] [data-revoke]").forEach((b) =>
      b.addEventListener("click", () => {
        const id = Number(/** @type {HTMLElement} */ (b.closest("tr")).dataset.token);
        api.revokeToken(id).then(() => Promise.all([renderTokens(), renderAudit()]), (err) => fail("tokens", err));
      }),
    );
    body.querySelector("#token-form").addEventListener("submit", (e) => {
      e.preventDefault();
      const data = new FormData(/** @type {HTMLFormElement} */ (e.target));
      api.createToken(Number(data.get("fleet")), String(data.get("name")).trim(), /** @type {any} */ (data.get("role"))).then(
        (t) =>
          renderAudit() &&
          renderTokens(`<div class="notice" id="new-token"><p>The token for <b>${esc(t.name)}</b>, shown only now (send it as <code>Authorization: Bearer …</code>, or <code>mrec ingest --server URL --token …</code>):</p>
            <p><code class="secret">${esc(t.token)}</code></p></div>`),
        (err) => fail("tokens", err),
      );
    });
  }

  async function renderShares() {
    const body = el.querySelector("#shares .body");
    const shares = await api.shares();
    if (disposed) return;
    body.innerHTML = `<table class="data"><thead><tr><th>What</th><th>Made by</th><th>Made</th><th>Expires</th><th></th></tr></thead>
      <tbody>${shares
        .map(
          (s) => `<tr data-share="${s.id}"><td>${s.kind === "recording" ? `<a href="#/recordings/${s.target_id}">recording ${s.target_id}</a>` : `dump ${s.target_id}`}</td>
          <td>${esc(s.created_by)}</td><td>${esc(utc(s.created_at))}</td><td>${esc(utc(s.expires_at))}${s.expired ? " (expired)" : ""}</td>
          <td>${s.revoked_at ? `revoked ${esc(utc(s.revoked_at))}` : `<button type="button" data-revoke>Revoke</button>`}</td></tr>`,
        )
        .join("") || `<tr><td colspan="5" class="muted">No share links yet. A recording's page makes one (Share…).</td></tr>`}</tbody></table>`;
    body.querySelectorAll("tr[data-share] [data-revoke]").forEach((b) =>
      b.addEventListener("click", () => {
        const id = Number(/** @type {HTMLElement} */ (b.closest("tr")).dataset.share);
        api.revokeShare(id).then(() => Promise.all([renderShares(), renderAudit()]), (err) => fail("shares", err));
      }),
    );
  }

  async function renderAudit() {
    const body = el.querySelector("#audit .body");
    const entries = await api.audit(200);
    if (disposed) return;
    body.innerHTML = `<div class="table-scroll"><table class="data" id="audit-table"><thead><tr><th>When (UTC)</th><th>Who</th><th>What</th><th>On</th><th>Details</th></tr></thead>
      <tbody>${entries
        .map(
          (e) => `<tr><td>${esc(utc(e.at))}</td><td>${esc(e.actor)}</td><td>${esc(e.action)}</td><td>${esc(e.target)}</td>
          <td class="muted">${esc(Object.entries(e.detail || {}).filter(([, v]) => v != null).map(([k, v]) => `${k}: ${typeof v === "object" ? JSON.stringify(v) : v}`).join("; "))}</td></tr>`,
        )
        .join("") || `<tr><td colspan="5" class="muted">Nothing yet.</td></tr>`}</tbody></table></div>`;
  }

  renderMembers().catch((err) => fail("members", err));
  renderTokens().catch((err) => fail("tokens", err));
  renderShares().catch((err) => fail("shares", err));
  renderAudit().catch((err) => fail("audit", err));
  return {
    dispose() {
      disposed = true;
    },
  };
}
