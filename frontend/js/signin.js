// The sign-in page: name and password to POST /api/session (the server sets an HttpOnly
// session cookie), then back to the page that sent people here (`#next=` holds its hash).

import { api } from "./api.js";

const form = /** @type {HTMLFormElement} */ (document.getElementById("signin-form"));
const error = /** @type {HTMLElement} */ (document.getElementById("signin-error"));
const submit = /** @type {HTMLButtonElement} */ (document.getElementById("signin-submit"));

/** The dashboard address to go back to: only a hash route of this origin. */
function next() {
  const hash = new URLSearchParams(location.hash.slice(1)).get("next") || "";
  return "./" + (hash.startsWith("#/") ? hash : "");
}

form.addEventListener("submit", async (e) => {
  e.preventDefault();
  const name = /** @type {HTMLInputElement} */ (document.getElementById("signin-name")).value.trim();
  const password = /** @type {HTMLInputElement} */ (document.getElementById("signin-password")).value;
  submit.disabled = true;
  error.hidden = true;
  try {
    await api.signIn(name, password);
    location.replace(next());
  } catch (err) {
    error.textContent = /** @type {Error} */ (err).message;
    error.hidden = false;
    submit.disabled = false;
  }
});

// Signed in already (another tab, a one-time link): straight on.
api.session().then((me) => {
  if (me.kind !== "anonymous") location.replace(next());
}, () => {});
