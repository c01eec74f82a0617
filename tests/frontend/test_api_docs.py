"""Issue 10.2: /docs (Swagger UI) is served from our own origin, from the files the
fastapi-offline package ships, under the dashboard's Content-Security-Policy, signed-in only.
A real server on 127.0.0.1 and a real Chromium that records every request."""

from __future__ import annotations

import httpx
from frontend_testkit import watch_csp


def test_docs_render_the_operations_offline_under_the_csp(server, make_page):
    rp = make_page()
    page = rp.page
    refused = watch_csp(page)
    r = page.goto(server.url + "/docs")
    assert r.status == 200 and "default-src 'self'" in r.headers["content-security-policy"]
    operations = page.locator(".opblock")
    operations.first.wait_for()
    page.locator(".opblock-summary-path", has_text="/api/dumps/{dump_id}/reprocess").first.wait_for()
    assert operations.count() >= 40, operations.count()
    # an operation opens with its parameters and answers (the schema was read whole)
    page.locator(".opblock-summary-path", has_text="/api/live/sessions/{session_id}/stream").first.click()
    page.locator(".opblock-body .responses-table").first.wait_for()
    assert rp.outside_requests() == [], rp.outside_requests()
    assert page.evaluate("window.__csp") == [] and refused == [], (page.evaluate("window.__csp"), refused)
    assert rp.errors == [], rp.errors


def test_docs_are_for_signed_in_users_only(server):
    with httpx.Client(base_url=server.url, timeout=60) as anonymous, server.client() as signed_in:
        for path in ("/docs", "/docs/assets/swagger-ui-bundle.js", "/docs/assets/swagger-ui.css"):
            r = anonymous.get(path)
            assert r.status_code == 401 and r.json()["error"]["code"] == "unauthorized", (path, r.text)
            assert signed_in.get(path).status_code == 200, path
        assert anonymous.get("/redoc").status_code == 404, "FastAPI's CDN pages are off"
        js = signed_in.get("/docs/assets/swagger-ui-bundle.js")
        assert js.headers["content-type"].startswith("text/javascript") and b"SwaggerUIBundle" in js.content
        for name in ("../core.py", "index.html", "redoc.standalone.js"):
            assert signed_in.get(f"/docs/assets/{name}").status_code == 404, name
