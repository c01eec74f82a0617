"""Issue 10 section 2 in a real Chromium: a page on another origin (a second HTTP server on
another port of 127.0.0.1) tries the attacks the issue found (a no-cors multipart upload, a
reprocess POST, a WebSocket to /api/live/ws), a DNS-rebinding page (another host name resolved
to mrec's address and port) reads and writes; each is refused, while the dashboard on its own
origin still uploads and streams. Then the dashboard's pages, the live page and the 3D view
run under their Content-Security-Policy without a single violation."""

from __future__ import annotations

import base64
import http.server
import threading

import pytest
from conftest import CHROMIUM, CHROMIUM_ARGS
from frontend_testkit import CSP_WATCH, fused_site, upload, wait_until

pytestmark = pytest.mark.browser

ATTACK_JS = """
window.results = {};
(async () => {
  const T = %(target)r, WS = %(ws)r, DUMP_ID = %(dump_id)d;
  const bytes = Uint8Array.from(atob(%(dump_b64)r), (c) => c.charCodeAt(0));
  const form = new FormData();
  form.append("file", new Blob([bytes]), "pwned.bin");
  const sent = async (what, url, init) => {
    try { await fetch(url, init); window.results[what] = "sent"; } catch (e) { window.results[what] = "failed: " + e; }
  };
  await sent("upload", T + "/api/dumps", { method: "POST", mode: "no-cors", body: form });
  await sent("reprocess", T + "/api/dumps/" + DUMP_ID + "/reprocess", { method: "POST", mode: "no-cors" });
  await sent("rename", T + "/api/boards/4242", { method: "POST", mode: "no-cors", body: "x" });
  await new Promise((done) => {
    const ws = new WebSocket(WS + "/api/live/ws");
    const ws_result = (window.results.ws = { opened: false, messages: 0, closed: false });
    ws.onopen = () => { ws_result.opened = true; };
    ws.onmessage = () => { ws_result.messages++; };
    ws.onclose = () => { ws_result.closed = true; done(); };
  });
  window.results.done = true;
})();
"""


class ForeignSite:
    """Another origin on this machine: an HTTP server on its own port serving one attack page."""

    def __init__(self, page_html: str):
        body = page_html.encode()

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):
                self.send_response(200)
                self.send_header("Content-Type", "text/html; charset=utf-8")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):
                pass

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def __enter__(self) -> ForeignSite:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


def test_a_foreign_page_attacks_and_everything_is_refused(server, client, dump_image, make_page):
    dump = upload(client, dump_image)["dump"]
    jobs_before = client.get("/api/jobs").json()
    board_before = client.get("/api/boards").json()
    script = ATTACK_JS % {
        "target": server.url,
        "ws": server.ws_url,
        "dump_id": dump["id"],
        "dump_b64": base64.b64encode(dump_image[: 256 * 1024]).decode(),
    }
    with ForeignSite(f"<!doctype html><title>cute cats</title><script>{script}</script>") as site:
        rp = make_page()
        page = rp.page
        failed: list[str] = []
        page.on("requestfailed", lambda r: failed.append(f"{r.method} {r.url} {r.failure}"))
        page.goto(site.url + "/attack.html")
        page.wait_for_function("() => window.results && window.results.done === true")
        results = page.evaluate("window.results")
    # the browser sent each one and mrec answered (a 403 in words); the page never sees the
    # answer (Cross-Origin-Resource-Policy: same-origin blocks it from a foreign page)
    for path in ("/api/dumps", f"/api/dumps/{dump['id']}/reprocess", "/api/boards/4242"):
        assert f"POST {server.url}{path} net::ERR_BLOCKED_BY_RESPONSE" in " ".join(failed), (path, failed, results)
    assert client.get("/api/dumps").json() == [client.get(f"/api/dumps/{dump['id']}").json()], "no dump stored"
    assert client.get("/api/jobs").json() == jobs_before, "no reprocess queued"
    assert client.get("/api/boards").json() == board_before
    assert results["ws"] == {"opened": False, "messages": 0, "closed": True}, results["ws"]


def test_a_rebinding_page_cannot_read_or_write(server, client, browser):
    """A page of http://rebind.test:PORT (the attacker's name, then resolved to mrec's address:
    here Chromium's resolver maps it) is same-origin with mrec in the browser's eyes; its reads
    and writes reach mrec with `Host: rebind.test:PORT` and are refused."""
    attacker = f"http://rebind.test:{server.port}"
    args = [a for a in CHROMIUM_ARGS if not a.startswith("--host-resolver-rules")]
    args.append("--host-resolver-rules=MAP rebind.test 127.0.0.1, MAP * ~NOTFOUND, EXCLUDE 127.0.0.1")
    probe = """async () => {
      const read = await fetch("/api/recordings");
      const form = new FormData();
      form.append("file", new Blob([new Uint8Array([1, 2, 3])]), "x.bin");
      const write = await fetch("/api/dumps", { method: "POST", body: form });
      return { read: read.status, readBody: await read.json(), write: write.status };
    }"""
    # a second Chromium, with its own resolver rules, from the session's Playwright
    rebinding = browser.browser_type.launch(executable_path=CHROMIUM, headless=True, args=args)
    try:
        page = rebinding.new_page()
        page.set_default_timeout(120_000)
        # mrec answers the rebound name with 400; the page that holds that answer has the origin
        # http://rebind.test:PORT, as the attacker's page has once the name points at mrec
        assert page.goto(attacker + "/").status == 400
        seen = page.evaluate(probe)
    finally:
        rebinding.close()
    assert seen["read"] == 400 and seen["readBody"]["error"]["code"] == "host_not_allowed", seen
    assert seen["write"] == 400, seen
    assert client.get("/api/dumps").json() == []


def test_the_dashboard_on_its_own_origin_still_uploads_and_streams(server, client, dump_image, make_page):
    rp = make_page()
    page = rp.page
    page.goto(server.url + "/")
    seen = page.evaluate(
        """async (b64) => {
          const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
          const form = new FormData();
          form.append("file", new Blob([bytes]), "board.bin");
          const up = await fetch("/api/dumps", { method: "POST", body: form });
          const first = await new Promise((done) => {
            const ws = new WebSocket(location.origin.replace("http", "ws") + "/api/live/ws");
            ws.onmessage = (m) => { ws.close(); done(JSON.parse(m.data).type); };
            ws.onclose = () => done("closed");
          });
          return { upload: up.status, ws: first };
        }""",
        base64.b64encode(dump_image).decode(),
    )
    assert seen == {"upload": 201, "ws": "sessions"}, seen
    assert len(client.get("/api/dumps").json()) == 1


@pytest.fixture(scope="module")
def site(car_dump_fused, tmp_path_factory):
    """The car figure-eight fused once a session (frontend/conftest.py), on this module's copy
    (make_page signs in to site["server"] in a test that has no `server`)."""
    with fused_site(car_dump_fused, tmp_path_factory.mktemp("data")) as s:
        yield s


def test_the_dashboard_live_page_and_3d_view_run_under_their_csp(site, make_page):
    server, client = site["server"], site["client"]
    rec_id = client.get(f"/api/dumps/{site['dump_id']}").json()["recording_ids"][0]

    rp = make_page()
    page = rp.page
    page.context.add_init_script(CSP_WATCH)
    console: list[str] = []
    page.on("console", lambda m: console.append(m.text))

    r = page.goto(server.url + "/")
    assert "default-src 'self'" in r.headers["content-security-policy"]
    page.locator("#recordings-table").wait_for()

    page.goto(f"{server.url}/#/recordings/{rec_id}")
    page.wait_for_function("() => window.mrec && window.mrec.recording && window.mrec.recording.id === %d" % rec_id)
    frame = page.frame_locator("#view3d iframe")
    frame.locator("canvas").first.wait_for()
    sessions = [s for s in server.hub.sessions() if s.key == f"recording:{rec_id}"]
    wait_until(lambda: sessions and len(sessions[-1].server.get_clients()) > 0, "viser connected via the relay", page)
    viser_frame = next(f for f in page.frames if "/viewer/" in f.url)
    viser_frame.wait_for_function("() => document.querySelectorAll('canvas').length > 0")
    page.wait_for_timeout(2000)  # the scene's first messages and frames
    violations = page.evaluate("window.__csp") + viser_frame.evaluate("window.__csp || []")

    page.goto(server.url + "/#/live")
    page.locator("#port-select").wait_for()
    page.goto(server.url + "/live.html")  # the old address: its meta refresh, no inline script
    page.wait_for_url(server.url + "/#/live")
    violations += page.evaluate("window.__csp")

    refused = [m for m in console if "Content Security Policy" in m or "Refused to" in m]
    assert violations == [] and refused == [], (violations, refused)
    assert rp.errors == [], rp.errors


def test_a_failed_page_offers_try_again_under_the_csp(server, make_page):
    """The shell's failure panels ("The server did not answer") had an inline onclick, which the
    CSP refuses: the button did nothing, and Firefox logged a violation when a navigation cut the
    session request. Their handlers are attached from the script."""
    rp = make_page()
    page = rp.page
    page.context.add_init_script(CSP_WATCH)
    page.route("**/api/session", lambda route: route.abort())
    page.goto(server.url + "/")
    page.get_by_role("heading", name="The server did not answer").wait_for()
    page.unroute("**/api/session")
    page.get_by_role("button", name="Try again").click()
    page.get_by_role("heading", name="Boards", exact=True).wait_for()  # the reload signed in and drew the fleet
    assert page.evaluate("window.__csp") == []
