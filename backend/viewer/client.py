"""viser's client page as the dashboard serves it: viser 1.1.1's own page, with one small script
in front of it so the 3D view draws a frame only when something changed.

viser's canvas renders on demand (react-three-fiber's frameloop "demand"), but it also draws a
"heartbeat" frame every second and a quarter second of frames after each update, as a safety
net. On a GPU that is nothing; with software WebGL (SwiftShader in headless Chromium, a VM or a
machine without a GPU) one frame of the 3D view costs 0.2-1 CPU seconds, so an idle recording
page kept half a core busy (docs/benchmarks/frontend.md). viser has no switch for the heartbeat.

The script parks the page's animation frames unless something changed in the last
`AWAKE_MS`: a message from viser's WebSocket worker (scene updates, the model's pose at the
cursor, a camera moved by "follow"), input in the view (pointer, wheel, keys, touch), a resize,
or the page becoming visible. A parked frame runs at the next change, so no update is lost,
and orbiting, zooming and replaying draw as before.
"""

from __future__ import annotations

import base64
import hashlib
import re
from functools import lru_cache
from pathlib import Path

import viser

VISER_CLIENT_HTML = Path(viser.__file__).parent / "client" / "build" / "index.html"
AWAKE_MS = 1500  # frames keep running this long after the last change (camera damping settles)

RENDER_GATE_JS = (
    """<script>
/* mrec: the 3D view draws only when something changed (backend/viewer/client.py). */
(() => {
  const AWAKE_MS = %d;
  const raf = window.requestAnimationFrame.bind(window);
  const caf = window.cancelAnimationFrame.bind(window);
  const parked = new Map(); // our id -> callback, until the next change
  const started = new Map(); // our id of a parked frame -> the browser's id once it runs
  let awakeUntil = 0, nextId = 0;
  const gate = { parked: 0, passed: 0 };
  window.__mrecRenderGate = gate;
  function wake() {
    awakeUntil = performance.now() + AWAKE_MS;
    for (const [id, cb] of parked) started.set(id, raf((t) => { started.delete(id); cb(t); }));
    parked.clear();
    gate.parked = 0;
  }
  window.requestAnimationFrame = (cb) => {
    if (performance.now() < awakeUntil) { gate.passed++; return raf(cb); }
    const id = --nextId; // negative: never one of the browser's ids
    parked.set(id, cb);
    gate.parked = parked.size;
    return id;
  };
  window.cancelAnimationFrame = (id) => {
    if (id >= 0) return caf(id);
    parked.delete(id);
    if (started.has(id)) { caf(started.get(id)); started.delete(id); }
    gate.parked = parked.size;
  };
  const NativeWorker = window.Worker;
  window.Worker = class extends NativeWorker {
    constructor(...args) {
      super(...args);
      this.addEventListener("message", wake);
    }
  };
  for (const type of ["pointerdown", "pointermove", "pointerup", "wheel", "keydown", "keyup", "touchstart", "touchmove", "resize"])
    window.addEventListener(type, wake, { capture: true, passive: true });
  document.addEventListener("visibilitychange", wake);
  wake();
})();
</script>"""
    % AWAKE_MS
)


@lru_cache(maxsize=1)
def client_page() -> bytes:
    """viser's client page with the render gate as the first script of its <head>."""
    html = VISER_CLIENT_HTML.read_text(encoding="utf-8")
    head = html.index("<head>") + len("<head>")
    return (html[:head] + RENDER_GATE_JS + html[head:]).encode("utf-8")


def _inline_script_hashes(html: str) -> list[str]:
    """CSP hash sources ('sha256-...') of the page's inline scripts, exactly as served."""
    hashes = []
    for match in re.finditer(r"<script(?![^>]*\ssrc=)[^>]*>(.*?)</script>", html, re.S):
        digest = hashlib.sha256(match.group(1).encode("utf-8")).digest()
        hashes.append(f"'sha256-{base64.b64encode(digest).decode()}'")
    return hashes


@lru_cache(maxsize=1)
def client_page_csp() -> str:
    """The Content-Security-Policy of viser's page, allowing exactly what it needs:
    - its two inline scripts by hash (the render gate above and viser's loader), and with
      'strict-dynamic' the module script the loader creates from the page's packed payload;
    - 'wasm-unsafe-eval': the loader decompresses the payload with a zstd WebAssembly module;
    - style-src 'unsafe-inline': the loader and the app's UI library insert <style> elements
      (styles cannot run script; the page shows no user-supplied markup);
    - blob: for the images and workers the 3D scene makes in memory, and data: for what the
      bundle carries inline and fetches (its WebAssembly decoders, the environment map);
    and, like the dashboard, nothing from any other origin, framed only by our own pages."""
    scripts = " ".join(_inline_script_hashes(client_page().decode("utf-8")))
    return "; ".join(
        [
            "default-src 'self'",
            f"script-src {scripts} 'strict-dynamic' 'unsafe-eval' 'wasm-unsafe-eval'",
            "style-src 'self' 'unsafe-inline'",
            "img-src 'self' data: blob:",
            "font-src 'self' data:",
            "worker-src 'self' blob:",
            "connect-src 'self' data: blob:",
            "object-src 'none'",
            "base-uri 'self'",
            "form-action 'self'",
            "frame-ancestors 'self'",
        ]
    )
