// The viser 3D view embedded in a page: frames viser's client through the backend's relay (same
// origin, same port) and, for a recording, moves the model to the page's cursor time over a
// WebSocket. The recording page opens its own viewer session; the live page shows the session the
// backend keeps for the board (it is the backend's to close).

import { api, wsUrl } from "./api.js";

/** @typedef {{client_path: string, ws_path: string, cursor_ws_path?: string, token: string}} ViewInfo */

export class Viewer3D {
  /** @param {HTMLElement} host the element to fill */
  constructor(host, message = "Preparing the 3D view…") {
    this.host = host;
    /** @type {ViewInfo | null} */
    this.info = null;
    /** @type {WebSocket | null} */
    this.ws = null;
    /** @type {number | null} */
    this.pending = null;
    /** @type {number | null} */
    this.lastSent = null;
    this.follow = false;
    this.followChanged = false;
    this.focusNext = false; // the next time sent brings the cameras close to the model
    this.closed = false;
    this.owned = false; // a session this page opened (and so closes)
    /** @type {HTMLIFrameElement | null} */
    this.frame = null;
    /** @type {number | null} */
    this.raf = null;
    /** @type {string | null | undefined} the struck face to show once the session is open */
    this.face = undefined;
    host.innerHTML = `<div class="viewer-msg">${message}</div>`;
  }

  /** Open a session for a recording (POST /api/viewer/sessions) and show it. @param {number} recordingId */
  async open(recordingId) {
    const info = await api.viewer.open(recordingId);
    if (this.closed) {
      api.viewer.close(info.token);
      return null;
    }
    this.owned = true;
    this.attach(info);
    if (this.face !== undefined) this.highlight(this.face);
    return info;
  }

  /** Show a session: a recording's (with a cursor socket) or a live board's. @param {ViewInfo} info */
  attach(info) {
    if (this.info && this.info.ws_path === info.ws_path) return;
    this.info = info;
    const frame = document.createElement("iframe");
    frame.title = "3D view of the trajectory and the vehicle";
    frame.src = `${info.client_path}?websocket=${encodeURIComponent(wsUrl(info.ws_path))}`;
    frame.setAttribute("allow", "fullscreen");
    frame.dataset.testid = "viewer";
    this.host.replaceChildren(frame);
    this.frame = frame;
    if (info.cursor_ws_path) this.connectCursor();
  }

  connectCursor() {
    if (this.closed || !this.info?.cursor_ws_path) return;
    const ws = new WebSocket(wsUrl(this.info.cursor_ws_path));
    this.ws = ws;
    ws.onopen = () => this.flush();
    ws.onclose = () => {
      if (!this.closed) setTimeout(() => this.connectCursor(), 1000);
    };
  }

  /** Move the model to t_s (seconds since the recording start); sends at most once a frame. @param {number} t_s */
  setTime(t_s) {
    this.pending = t_s;
    if (this.raf) return;
    this.raf = requestAnimationFrame(() => {
      this.raf = null;
      this.flush();
    });
  }

  /** Show the face an event struck on the model in red (null clears); sent once the session is
   * open. @param {string | null} face */
  highlight(face) {
    this.face = face;
    if (!this.info || !this.owned || this.closed) return;
    api.viewer.highlight(this.info.token, face).catch(() => {
      /* the replay still works without the highlight (a face name the server does not know) */
    });
  }

  /** Move the model to t_s and bring the cameras close to it (an event's replay: the box, not
   * the whole track, fills the view). @param {number} t_s */
  focus(t_s) {
    this.pending = t_s;
    this.focusNext = true;
    this.flush();
  }

  /** Cameras follow the model (on) or stay where people put them (off). @param {boolean} on */
  setFollow(on) {
    this.follow = on;
    this.pending = this.pending ?? this.lastSent ?? null;
    this.followChanged = true;
    this.flush();
  }

  flush() {
    if (this.pending == null || !this.ws || this.ws.readyState !== WebSocket.OPEN) return;
    /** @type {{t_s: number, follow?: boolean, focus?: boolean}} */
    const msg = { t_s: this.pending };
    if (this.focusNext) {
      msg.focus = true;
      this.focusNext = false;
    }
    if (this.followChanged || this.follow) {
      msg.follow = Boolean(this.follow);
      this.followChanged = false;
    }
    this.ws.send(JSON.stringify(msg));
    this.lastSent = this.pending;
    this.pending = null;
  }

  dispose() {
    if (this.closed) return;
    this.closed = true;
    if (this.ws) this.ws.close();
    if (this.info && this.owned) api.viewer.close(this.info.token);
  }
}
