"""The 3D view renders on change only (issue 15 item 21): an idle recording page's viser canvas
runs no animation frames (it drew a heartbeat frame every second, each a software-WebGL render
in headless Chromium); a moved cursor or an orbit draws again. The page's CPU before and after
is in docs/benchmarks/frontend.md (benchmarks/idle_page_cpu.py)."""

from __future__ import annotations

import pytest
from frontend_testkit import fused_site

pytestmark = pytest.mark.browser

# Count the animation frames the 3D view's page really runs (installed before its own scripts,
# so anything that defers a frame sits in front of this counter).
COUNT_FRAMES = """(() => {
  if (!location.pathname.startsWith('/viewer/')) return;
  const raf = window.requestAnimationFrame.bind(window);
  window.__framesRun = 0;
  window.requestAnimationFrame = (cb) => raf((t) => { window.__framesRun++; cb(t); });
})();"""

# True once no frame has run for `quiet_ms` of the page's own clock (polled by wait_for_function).
QUIET_FOR = """(quietMs) => {
  const now = performance.now();
  if (window.__seen !== window.__framesRun) { window.__seen = window.__framesRun; window.__since = now; }
  return now - window.__since >= quietMs;
}"""


@pytest.fixture(scope="module")
def site(car_dump_fused, tmp_path_factory):
    """The car figure-eight fused once a session (frontend/conftest.py), on this module's copy."""
    with fused_site(car_dump_fused, tmp_path_factory.mktemp("data")) as s:
        yield s


def test_the_idle_3d_view_draws_no_frames_until_something_changes(site, make_page):
    server, client = site["server"], site["client"]
    rec_id = client.get(f"/api/dumps/{site['dump_id']}").json()["recording_ids"][-1]
    rp = make_page(1280, 800)
    rp.context.add_init_script(script=COUNT_FRAMES)
    page = rp.page
    page.goto(f"{server.url}/#/recordings/{rec_id}")
    page.frame_locator("#view3d iframe").locator("canvas").first.wait_for()
    frame = next(f for f in page.frames if "/viewer/" in f.url)
    frame.wait_for_function("() => window.__framesRun > 0")  # it draws the scene
    # idle: a 3 s stretch with no frame at all (before: a frame every second, forever)
    frame.wait_for_function(QUIET_FOR, arg=3000, polling=200)
    before = frame.evaluate("window.__framesRun")

    # a change: hovering Fig 7 moves the model (its pose arrives from viser) and frames run again
    page.locator("#fig7 .u-over").scroll_into_view_if_needed()
    box = page.locator("#fig7 .u-over").bounding_box()
    page.mouse.move(box["x"] + box["width"] * 0.3, box["y"] + box["height"] / 2)
    page.mouse.move(box["x"] + box["width"] * 0.6, box["y"] + box["height"] / 2, steps=5)
    frame.wait_for_function(f"() => window.__framesRun > {before}")
    # and it settles again
    frame.wait_for_function(QUIET_FOR, arg=3000, polling=200)
    # orbiting the camera draws too (input in the view)
    settled = frame.evaluate("window.__framesRun")
    canvas = page.frame_locator("#view3d iframe").locator("canvas").first.bounding_box()
    page.mouse.move(canvas["x"] + canvas["width"] / 2, canvas["y"] + canvas["height"] / 2)
    page.mouse.down()
    page.mouse.move(canvas["x"] + canvas["width"] / 2 + 60, canvas["y"] + canvas["height"] / 2, steps=6)
    page.mouse.up()
    frame.wait_for_function(f"() => window.__framesRun > {settled}")
    assert rp.outside_requests() == [] and rp.errors == []
