"""The dashboard in Chromium: from an empty fleet to Figs 5-7 and the 3D replay by
uploading one simulated dump through the page; duplicates and rejects in words; the
charts' points; the chart cursor moving the viser model; no request off 127.0.0.1."""

from __future__ import annotations

import numpy as np
import pytest
from frontend_testkit import wait_until

from backend.viewer import RecordingScene

pytestmark = pytest.mark.browser

SERIES_QUERY = (
    "fields=east_m,north_m,lat_deg,lon_deg,speed_mps,airspeed_mps,roll_deg,pitch_deg,heading_deg,alt_m&points=3000"
)

# Every upload row's state changes, in order, kept by the page itself.
WATCH_STATES = """() => {
  window.__states = {};
  new MutationObserver((muts) => {
    for (const m of muts) {
      const el = m.target.closest ? m.target.closest('.upload') : null;
      if (!el || !el.dataset.state) continue;
      const k = el.dataset.filename;
      const seen = (window.__states[k] = window.__states[k] || []);
      if (seen[seen.length - 1] !== el.dataset.state) seen.push(el.dataset.state);
    }
  }).observe(document.getElementById('uploads'), {subtree: true, attributes: true, attributeFilter: ['data-state']});
}"""

# Drop files on the page the way a browser does: a drop event carrying a DataTransfer.
DROP = """async ({dumpUrl}) => {
  const dt = new DataTransfer();
  const dump = await (await fetch(dumpUrl)).blob();
  dt.items.add(new File([dump], 'same-dump-again.bin'));
  dt.items.add(new File(['time,roll\\n0,1\\n'], 'notes.csv', {type: 'text/csv'}));
  window.dispatchEvent(new DragEvent('dragenter', {dataTransfer: dt, bubbles: true}));
  window.dispatchEvent(new DragEvent('drop', {dataTransfer: dt, bubbles: true, cancelable: true}));
}"""


def _chart_box(page, selector):
    """Scroll a chart to the middle of the window and return its plot area's box."""
    page.evaluate(f"document.querySelector('{selector}').scrollIntoView({{block: 'center'}})")
    return page.locator(f"{selector} .u-over").bounding_box()


def _session_for(server, recording_id):
    sessions = [s for s in server.hub.sessions() if s.key == f"recording:{recording_id}"]
    return sessions[-1] if sessions else None


def test_empty_fleet_says_what_to_do(server, make_page, output_dir):
    rp = make_page(1280, 800)
    page = rp.page
    page.goto(server.url + "/")
    page.get_by_text("No boards yet").wait_for()
    assert page.get_by_role("button", name="Choose dump files…").is_visible()
    assert "make demo" in page.locator("#boards").inner_text()
    assert page.get_by_text("No recordings yet").is_visible()
    page.screenshot(path=str(output_dir / "01-empty-fleet-1280x800.png"))
    assert rp.outside_requests() == [] and rp.errors == []


def test_upload_to_figures_and_3d_replay(server, client, worker, dump_image, make_page, output_dir):
    rp = make_page(1280, 800)
    page = rp.page
    page.goto(server.url + "/")
    page.get_by_text("No boards yet").wait_for()
    page.evaluate(WATCH_STATES)

    # ---- upload through the picker; progress to done, then the report and a link
    page.set_input_files(
        "#file-picker", files=[{"name": "board-4242.bin", "mimeType": "application/octet-stream", "buffer": dump_image}]
    )
    row = page.locator('.upload[data-filename="board-4242.bin"]')
    # a guard against a hang only: in a fresh clone the first worker compiles the filter (280 s at load 17)
    row.locator(".detail a[data-recording]").first.wait_for(timeout=600_000)
    states = page.evaluate("window.__states['board-4242.bin']")
    assert states[0] == "uploading" and "processing" in states and states[-1] == "done", states
    assert "damage" in row.inner_text()
    dump_id = int(row.get_attribute("data-dump-id"))
    dump = client.get(f"/api/dumps/{dump_id}").json()
    assert dump["recording_ids"], dump
    page.locator("#boards-table").wait_for()
    page.screenshot(path=str(output_dir / "02-uploaded-1280x800.png"))

    # ---- the fleet lists the board and every recording
    recs = client.get("/api/recordings").json()
    assert page.locator("#recordings-table tbody tr").count() == len(recs)
    assert page.locator("#boards-table tbody tr").count() == len(client.get("/api/boards").json())

    # ---- sortable and filterable; the filters live in the URL
    page.locator('#recordings-table th[data-key="duration"]').click()
    assert page.locator('#recordings-table th[data-key="duration"]').get_attribute("aria-sort") == "descending"
    page.locator('#recordings-table th[data-key="duration"]').click()
    assert page.locator('#recordings-table th[data-key="duration"]').get_attribute("aria-sort") == "ascending"
    shortest = min(recs, key=lambda r: r["duration_s"])
    assert page.locator("#recordings-table tbody tr").first.get_attribute("data-recording") == str(shortest["id"])
    page.fill('#recordings input[name="to"]', "2000-01-01")
    page.get_by_text("No recordings match").wait_for()
    assert "to=2000-01-01" in page.url
    page.get_by_role("button", name="Show all recordings").click()
    page.locator("#recordings-table").wait_for()
    serial = str(recs[0]["board_serial"])
    page.select_option('#recordings select[name="board"]', serial)
    page.wait_for_function(f"() => location.hash.includes('board={serial}')")
    assert page.locator("#recordings-table tbody tr").count() == len(recs)

    # ---- dropping the same dump again and a CSV: "already there" with a link, and a reason in words
    page.evaluate(DROP, {"dumpUrl": f"/api/dumps/{dump_id}/raw"})
    dup = page.locator('.upload[data-filename="same-dump-again.bin"][data-state="duplicate"]')
    dup.wait_for(timeout=60_000)
    assert "already there" in dup.inner_text()
    assert dup.locator("a[data-recording]").count() >= 1
    bad = page.locator('.upload[data-filename="notes.csv"][data-state="rejected"]')
    bad.wait_for(timeout=60_000)
    reason = bad.locator(".detail").inner_text()
    assert reason.startswith("Not accepted:") and len(reason) > len("Not accepted: ") + 10, reason
    assert len(client.get("/api/dumps").json()) == 1  # nothing new stored
    page.screenshot(path=str(output_dir / "03-duplicate-and-rejected-1280x800.png"))

    # ---- open the recording from the upload row
    recs = [client.get(f"/api/recordings/{i}").json() for i in dump["recording_ids"]]
    rec_id = max(recs, key=lambda r: r["summary"].get("distance_m") or 0.0)["id"]  # the one that drives
    row.locator(f'.detail a[data-recording="{rec_id}"]').click()
    page.wait_for_function("() => window.mrec && window.mrec.recording && window.mrec.recording.id === %d" % rec_id)
    assert page.url.endswith(f"#/recordings/{rec_id}")

    # ---- the three figures hold the points the API serves for the same query
    expected = client.get(f"/api/recordings/{rec_id}/series?{SERIES_QUERY}").json()
    n = expected["n"]
    assert n >= 100
    counts = page.evaluate("""() => { const r = window.mrec.recording; return {
        trace: r.trace.u.data[1][0].length, speed: r.charts.speed.data[0].length,
        speedSeries: r.charts.speed.series.length - 1, roll: r.charts.roll.data[0].length,
        alt: r.charts.alt.data[0].length }; }""")
    # airspeed is drawn only for a board with a pitot (measures_airspeed; none by default)
    speed_series = 2 if client.get(f"/api/recordings/{rec_id}").json()["measures_airspeed"] else 1
    assert counts == {"trace": n, "speed": n, "speedSeries": speed_series, "roll": n, "alt": n}, counts
    # Every chart's canvas has ink on it (it drew something, not a blank box).
    inked = page.evaluate("""() => [...document.querySelectorAll('.chart-host canvas')].map((c) => {
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let n = 0; for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++; return n; })""")
    assert len(inked) == 5 and all(v > 1000 for v in inked), inked

    # ---- the 3D view: its viser server holds the trajectory and the model, and a browser is on it
    wait_until(lambda: _session_for(server, rec_id) is not None, "a viewer session for the page", page)
    session = _session_for(server, rec_id)
    scene = session.server.scene
    assert scene.get_handle_by_name(RecordingScene.TRAJECTORY) is not None
    assert scene.get_handle_by_name(RecordingScene.MODEL) is not None
    vehicle = scene.get_handle_by_name(RecordingScene.VEHICLE)
    wait_until(
        lambda: len(session.server.get_clients()) > 0, "the framed viser client connected through the relay", page
    )
    page.frame_locator("#view3d iframe").locator("canvas").first.wait_for()

    # ---- hovering the roll chart moves the cursor in every chart and moves the model
    before_pos, before_q = np.array(vehicle.position), np.array(vehicle.wxyz)
    box = _chart_box(page, "#fig7")
    page.mouse.move(box["x"] + box["width"] * 0.7, box["y"] + box["height"] * 0.5)
    wait_until(
        lambda: not (np.allclose(vehicle.position, before_pos) and np.allclose(vehicle.wxyz, before_q)),
        "the model moved with the chart cursor",
        page,
    )
    hover_t = page.evaluate("window.mrec.recording.state.hover")
    assert hover_t is not None
    wait_until(lambda: abs(session.scene.t_s - hover_t) < 1e-6, "the model at the hovered time", page)
    pos, q = session.scene.track.pose_at(hover_t)
    np.testing.assert_allclose(vehicle.position, pos, atol=1e-6)
    lefts = page.evaluate("Object.values(window.mrec.recording.charts).map((u) => Math.round(u.cursor.left))")
    assert len(set(lefts)) == 1 and lefts[0] > 0, lefts  # one cursor shared by all charts
    page.evaluate("window.scrollTo(0, 0)")  # a full-page shot of a scrolled page repeats the sticky bar
    page.screenshot(path=str(output_dir / "04-recording-hover-1280x800.png"), full_page=True)

    # ---- "follow": the framed client's camera keeps the model in the middle of the view
    page.locator("#view3d .replay .follow").check()
    box = _chart_box(page, "#fig7")
    (viser_client,) = session.server.get_clients().values()
    page.mouse.move(box["x"] + box["width"] * 0.4, box["y"] + box["height"] * 0.5)
    wait_until(
        lambda: np.allclose(viser_client.camera.look_at, vehicle.position, atol=1e-3),
        "the camera follows the model",
        page,
    )
    page.locator("#view3d .replay .follow").uncheck()
    box = _chart_box(page, "#fig7")  # the checkbox scrolled the page

    # ---- click puts the playhead there; space plays (the cursor and the model move), space pauses
    page.mouse.click(box["x"] + box["width"] * 0.2, box["y"] + box["height"] * 0.5)
    page.mouse.move(box["x"] + box["width"] * 0.2, box["y"] - 40)  # leave the chart: the model follows the playhead
    t_click = page.evaluate("window.mrec.recording.state.t")
    page.keyboard.press("Space")
    page.wait_for_function("() => window.mrec.recording.state.playing === true")
    page.wait_for_function(f"() => window.mrec.recording.state.t > {t_click} + 1")
    wait_until(lambda: session.scene.t_s > t_click + 0.5, "the replay moved the model", page)
    page.keyboard.press("Space")
    page.wait_for_function("() => window.mrec.recording.state.playing === false")

    # ---- zooming one chart zooms all of them
    page.mouse.move(box["x"] + box["width"] * 0.3, box["y"] + box["height"] * 0.5)
    page.mouse.down()
    page.mouse.move(box["x"] + box["width"] * 0.6, box["y"] + box["height"] * 0.5, steps=5)
    page.mouse.up()
    scales = page.evaluate("Object.values(window.mrec.recording.charts).map((u) => [u.scales.x.min, u.scales.x.max])")
    assert all(s == scales[0] for s in scales), scales
    full = expected["t_s"][-1] - expected["t_s"][0]
    assert scales[0][1] - scales[0][0] < 0.5 * full

    # ---- the URL is shareable: a fresh page at it shows the same window and playhead
    page.wait_for_function("() => location.hash.includes('from=')")
    shared = page.url
    rp2 = make_page(1920, 1080)
    rp2.page.goto(shared)
    rp2.page.wait_for_function("() => window.mrec && window.mrec.recording")
    again = rp2.page.evaluate("[window.mrec.recording.charts.speed.scales.x.min, window.mrec.recording.state.t]")
    assert again[0] == pytest.approx(scales[0][0], abs=0.1)
    assert again[1] == pytest.approx(page.evaluate("window.mrec.recording.state.t"), abs=0.1)
    rp2.page.frame_locator("#view3d iframe").locator("canvas").first.wait_for()
    rp2.page.screenshot(path=str(output_dir / "05-recording-shared-1920x1080.png"), full_page=True)

    assert rp.outside_requests() == [], rp.outside_requests()
    assert rp2.outside_requests() == [], rp2.outside_requests()
    assert rp.errors == [] and rp2.errors == [], rp.errors + rp2.errors
