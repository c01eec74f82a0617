"""The recording page as a transport reviewer uses it (issue 14 section 3), in Chromium on a real
server and `mrec worker` with the simulator's storage box (11 segments, with event bursts and
the trip's events): the events on the charts' time axis match the API; clicking one moves the
cursor, zooms the charts and replays it in the 3D view (read from the viser scene), with the
struck face highlighted; a burst's waveform chart holds the burst's samples, in g and m/s^2;
a picked field's chart draws the API's points and survives a reload."""

from __future__ import annotations

import math
import re

import pytest
from frontend_testkit import fused_site, wait_until
from playwright.sync_api import expect

pytestmark = pytest.mark.browser
# expect() retries until this, as a guard against hangs only (its 5 s default is a wall-clock
# limit a loaded machine misses; the pages' own default is the same 180 s, conftest.py)
expect.set_options(timeout=180_000)

G0_MPS2 = 9.80665


@pytest.fixture(scope="module")
def site(storage_box_fused, tmp_path_factory):
    """A real server on this module's copy of the session's fused storage box."""
    with fused_site(storage_box_fused, tmp_path_factory.mktemp("review"), client_timeout_s=60) as s:
        c = s["client"]
        recs = c.get("/api/recordings", params={"dump": s["dump_id"], "order": "oldest"}).json()
        bursts = {r["id"]: c.get(f"/api/recordings/{r['id']}/bursts").json() for r in recs}
        yield {**s, "recordings": recs, "bursts": bursts}


def open_recording(rp, site, rec_id: int, query: str = ""):
    page = rp.page
    page.goto(f"{site['server'].url}/#/recordings/{rec_id}{query}")
    page.wait_for_function("() => window.mrec && window.mrec.recording && window.mrec.recording.id === %d" % rec_id)
    return page


def test_a_picked_field_chart_draws_the_api_points_and_survives_a_reload(site, make_page, output_dir):
    c = site["client"]
    rec = max(site["recordings"], key=lambda r: r["n_samples"])
    rp = make_page(1280, 800)
    page = open_recording(rp, site, rec["id"])
    page.select_option("#field-picker .pick", "acc")
    page.locator("#fc-acc .u-over").wait_for()
    page.wait_for_function("() => new URLSearchParams(location.hash.split('?')[1]).get('charts') === 'acc'")
    api = c.get(
        f"/api/recordings/{rec['id']}/series", params={"fields": "acc_x_mps2,acc_y_mps2,acc_z_mps2", "points": 3000}
    ).json()
    drawn = page.evaluate("window.mrec.recording.fieldCharts.get('acc').u.data")
    assert drawn[0] == api["t_s"] and len(drawn) == 4
    for col, name in zip(drawn[1:], ("acc_x_mps2", "acc_y_mps2", "acc_z_mps2"), strict=True):
        assert col == api["series"][name]
    # the box stands or is carried: gravity is on Z, about 9.8 m/s^2
    z = [v for v in api["series"]["acc_z_mps2"] if v is not None]
    assert 8.0 < sorted(z)[len(z) // 2] < 11.5
    legend = page.locator("#fc-acc .readout").inner_text()
    assert "acceleration X" in legend and "m/s²" in legend
    # a second chart, then the link: both come back in the order picked
    page.select_option("#field-picker .pick", "temp")
    page.locator("#fc-temp .u-over").wait_for()
    page.wait_for_function("() => new URLSearchParams(location.hash.split('?')[1]).get('charts') === 'acc,temp'")
    # zooming moves the picked charts with the others
    page.evaluate("window.mrec.recording.group.setZoom(2, 12)")
    x = page.evaluate(
        "(() => { const u = window.mrec.recording.fieldCharts.get('temp').u; return [u.scales.x.min, u.scales.x.max]; })()"
    )
    assert x == pytest.approx([2, 12])
    page.screenshot(path=str(output_dir / "review-01-field-charts-1280x800.png"), full_page=True)
    page.reload()
    page.wait_for_function(
        "() => window.mrec.recording && window.mrec.recording.fieldCharts.size === 2"
        " && [...window.mrec.recording.fieldCharts.values()].every((c) => c.u)"
    )
    assert page.evaluate("[...window.mrec.recording.fieldCharts.keys()]") == ["acc", "temp"]
    assert page.evaluate("window.mrec.recording.fieldCharts.get('acc').u.data[0]") == api["t_s"]
    assert page.evaluate("window.mrec.recording.group.charts.length") == 4 + 2
    # the chosen ones are not offered twice; removing one takes it out of the link
    assert page.locator("#field-picker option[value=acc]").is_disabled()
    page.locator("#fc-acc .chart-close").click()
    page.wait_for_function("() => new URLSearchParams(location.hash.split('?')[1]).get('charts') === 'temp'")
    assert page.locator("#fc-acc").count() == 0 and page.evaluate("window.mrec.recording.group.charts.length") == 5
    assert rp.outside_requests() == [] and rp.errors == []


def test_the_burst_chart_shows_the_bursts_samples_in_g_and_mps2(site, make_page, output_dir):
    c = site["client"]
    rec_id, infos = max(site["bursts"].items(), key=lambda kv: len(kv[1]))
    assert infos, "the storage box records event bursts"
    rec = next(r for r in site["recordings"] if r["id"] == rec_id)
    rp = make_page(1280, 800)
    page = open_recording(rp, site, rec_id)
    rows = page.locator("#bursts .burst-open")
    rows.first.wait_for()
    assert rows.count() == len(infos)
    info = next((b for b in infos if b["saturated_samples"]), infos[-1])  # a shock at the rail, where there is one
    row = page.locator(f'#bursts .burst-open[data-burst="{info["burst_index"]}"]')
    # the row places the trigger on the recording's time axis: its 5 Hz record plus the offset
    t_trigger = (info["trigger_tick"] - rec["start_tick"]) / rec["rate_hz"] + info["trigger_offset_ms"] / 1000
    assert float(row.get_attribute("data-t")) == pytest.approx(t_trigger)
    row.click()
    view = page.locator("#bursts .burst-view")
    page.wait_for_function("() => document.querySelector('#bursts .burst-view')?.dataset.state === 'shown'")
    samples = c.get(f"/api/dumps/{rec['dump_id']}/bursts/{info['segment_index']}/{info['burst_index']}").json()
    data = page.evaluate("window.mrec.recording.burstChart.u.data")
    assert data[0] == samples["t_ms"]
    assert len(data) == 1 + len(samples["acc_channels"]) + 1  # the channels and |a|
    for drawn, col in zip(data[1:-1], samples["acc_g"], strict=True):
        assert drawn == col
    xyz = [samples["acc_channels"].index(n) for n in ("acc_x", "acc_y", "acc_z")]
    for i in range(0, len(samples["t_ms"]), 17):
        if all(samples["acc_g"][k][i] is not None for k in xyz):
            assert data[-1][i] == pytest.approx(math.sqrt(sum(samples["acc_g"][k][i] ** 2 for k in xyz)))
    # time in ms from the trigger, the pre-trigger part before 0
    assert data[0][0] < 0 < data[0][-1]
    assert sum(1 for t in data[0] if t < 0) == samples["pre_trigger_samples"]
    # the cursor went to the burst's trigger
    assert page.evaluate("window.mrec.recording.state.t") == pytest.approx(t_trigger, abs=0.01)
    # saturation: the samples at the rail are the API's
    sat = page.evaluate("window.mrec.recording.burstChart.saturated()")
    assert sat[: len(samples["acc_saturated"])] == samples["acc_saturated"]
    assert (sum(any(col[i] for col in samples["acc_saturated"]) for i in range(len(data[0]))) > 0) == (
        samples["saturated_samples"] > 0
    )
    if samples["peak_is_lower_bound"]:
        assert "(saturated)" in view.locator(".burst-figures").inner_text()
        assert row.locator(".badge.sat").count() == 1
    page.screenshot(path=str(output_dir / "review-02-burst-g-1280x800.png"), full_page=True)
    # events close together (two shocks in one second here) keep their flags apart, each hoverable
    page.wait_for_function("() => document.querySelector('#events')?.dataset.count !== undefined")
    flags = [
        page.locator("#fig7 .event-mark .flag").nth(i).bounding_box()
        for i in range(page.locator("#fig7 .event-mark .flag").count())
    ]
    for i, a in enumerate(flags):
        for b in flags[i + 1 :]:
            apart = (
                a["x"] + a["width"] <= b["x"]
                or b["x"] + b["width"] <= a["x"]
                or a["y"] + a["height"] <= b["y"]
                or b["y"] + b["height"] <= a["y"]
            )
            assert apart, (a, b)
    # m/s^2: the same samples times g0
    view.locator("input[value=mps2]").check()
    page.wait_for_function("() => document.querySelector('#bursts .burst-host')?.dataset.unit === 'mps2'")
    scaled = page.evaluate("window.mrec.recording.burstChart.u.data")
    k = xyz[2]
    for i in range(0, len(samples["t_ms"]), 23):
        if samples["acc_g"][k][i] is not None:
            assert scaled[1 + k][i] == pytest.approx(samples["acc_g"][k][i] * G0_MPS2)
    assert (
        "m/s²" in page.locator("#bursts .burst-host .u-axis").nth(1).inner_text()
        or page.evaluate("window.mrec.recording.burstChart.u.axes[1].label") == "acceleration (m/s²)"
    )
    # the link opens the same burst
    page.wait_for_function(f"() => location.hash.includes('burst={info['burst_index']}')")
    page.reload()
    page.wait_for_function("() => document.querySelector('#bursts .burst-view')?.dataset.state === 'shown'")
    assert page.evaluate("window.mrec.recording.burstChart.u.data[0]") == samples["t_ms"]
    assert rp.outside_requests() == [] and rp.errors == []


def _select_and_rest(page, flag, ev) -> float:
    """Click an event's flag; wait until the URL names it and the replay rests on its key time."""
    flag.click()
    page.wait_for_function(f"() => location.hash.includes('event={ev['id']}')")
    key = _key_time(ev)
    page.wait_for_function(
        f"() => !window.mrec.recording.state.playing && Math.abs(window.mrec.recording.state.t - {key}) < 0.05",
        polling=100,
    )
    return key


def _session_for(server, recording_id):
    sessions = [s for s in server.hub.sessions() if s.key == f"recording:{recording_id}"]
    return sessions[-1] if sessions else None


def _events(site):
    """Every recording's events, from the API, for the recordings that have any."""
    c = site["client"]
    out = {}
    for r in site["recordings"]:
        evs = c.get(f"/api/recordings/{r['id']}/events").json()
        if evs:
            out[r["id"]] = evs
    return out


def _key_time(ev) -> float:
    """Where the page puts an event on the recording's axis: its impact, peak or maximum."""
    for name in ("t_impact_s", "t_peak_s", "t_max_s"):
        if ev.get(name) is not None:
            return ev["t_recording_s"] + ev[name] - ev["t_s"]
    return ev["t_recording_s"]


def test_events_on_the_charts_match_the_api_and_a_click_replays_one_in_3d(site, make_page, output_dir):
    by_rec = _events(site)
    assert by_rec, "the storage box's trip has events (its drop, shocks and tilt)"
    # the recording with the most events, and in it an event with a struck face where there is one
    rec_id, evs = max(by_rec.items(), key=lambda kv: len(kv[1]))
    placed = [e for e in evs if e["t_recording_s"] is not None]
    ev = next((e for e in placed if e["struck_face"]), placed[0])
    rp = make_page(1280, 800)
    page = open_recording(rp, site, rec_id)
    page.wait_for_function(f"() => document.querySelector('#events')?.dataset.count === '{len(evs)}'")
    # ---- the flags: one per placed event on every time chart, at the API's times
    marks = page.evaluate("window.mrec.recording.group.marks.map((m) => [Number(m.id), m.t_s, m.letter])")
    assert sorted(m[0] for m in marks) == sorted(e["id"] for e in placed)
    for mid, t_s, letter in marks:
        e = next(x for x in placed if x["id"] == mid)
        assert t_s == pytest.approx(_key_time(e)) and letter == {"shock": "S", "drop": "D", "tilt": "T"}[e["kind"]]
    n_charts = page.evaluate("window.mrec.recording.group.charts.length")
    assert page.locator(".event-mark").count() == len(placed) * n_charts
    flag = page.locator(f'#fig7 .event-mark[data-id="{ev["id"]}"] .flag')
    flag.hover()
    tip = page.locator(f'#fig7 .event-mark[data-id="{ev["id"]}"] .tip')
    assert tip.is_visible() and ev["kind"] in tip.inner_text() and ev["severity"] in tip.inner_text()
    # ---- the list: one row per event
    assert page.locator("#events tr.event-row").count() == len(evs)
    page.screenshot(path=str(output_dir / "review-03-events-1280x800.png"), full_page=True)

    # ---- click the flag: the charts zoom around it, the replay runs through it and rests on it
    key = _select_and_rest(page, flag, ev)
    zoom = page.evaluate(
        "(() => { const u = window.mrec.recording.charts.roll; return [u.scales.x.min, u.scales.x.max]; })()"
    )
    assert zoom[0] <= key <= zoom[1] and zoom[1] - zoom[0] < 0.9 * (site_duration(site, rec_id))
    session = _session_for(site["server"], rec_id)
    assert session is not None
    wait_until(lambda: abs(session.scene.t_s - key) < 0.05, "the 3D view at the event", page)
    wait_until(lambda: session.scene.highlighted_face == ev["struck_face"], "the struck face highlighted", page)
    if ev["struck_face"]:
        from backend.viewer import RecordingScene

        assert session.server.scene.get_handle_by_name(RecordingScene.HIGHLIGHT) is not None
    assert page.locator(f'#events tr.event-row.selected[data-event-id="{ev["id"]}"]').count() == 1
    page.screenshot(path=str(output_dir / "review-04-event-replayed-1280x800.png"))

    # ---- the trip page's link: ?event= in a new page does the same
    other = placed[-1]
    rp2 = make_page(1280, 800)
    page2 = open_recording(rp2, site, rec_id, f"?event={other['id']}")
    k2 = _key_time(other)
    page2.wait_for_function(
        f"() => !window.mrec.recording.state.playing && Math.abs(window.mrec.recording.state.t - {k2}) < 0.05",
        polling=100,
    )
    s2 = _session_for(site["server"], rec_id)
    wait_until(
        lambda: abs(s2.scene.t_s - k2) < 0.05 and s2.scene.highlighted_face == other["struck_face"], "replayed", page2
    )
    # ---- and a row of the list selects its event too
    page2.locator(f'#events .event-go[data-event-id="{ev["id"]}"]').click()
    page2.wait_for_function(
        f"() => !window.mrec.recording.state.playing && Math.abs(window.mrec.recording.state.t - {key}) < 0.05",
        polling=100,
    )
    assert rp.outside_requests() == [] and rp.errors == [] and rp2.errors == []


def site_duration(site, rec_id) -> float:
    return next(r for r in site["recordings"] if r["id"] == rec_id)["duration_s"]


# ---- the review on the recording page, events on the trace, the camera, stops at rest, the
# dump's own profile (issue 14 section 3, issue 15 item 15)


def _viewer_page(make_page, site, name: str = "violet"):
    """A page signed in as a viewer of fleet 1 (made through the use cases, as the CLI)."""
    from backend.api.common import SESSION_COOKIE
    from backend.permissions import Actor
    from backend.usecases import accounts

    application = site["server"].application
    if application.store.accounts.find_user(name) is None:
        accounts.add_user(application, Actor.cli(), name, None)
    accounts.set_member(application, Actor.cli(), 1, name, "viewer")
    secret = accounts.open_session(application, Actor.cli(), name)
    rp = make_page(1280, 800, signed_in=False)
    rp.context.add_cookies([{"name": SESSION_COOKIE, "value": secret, "url": site["server"].url}])
    return rp


def test_a_reviewer_reviews_on_the_recording_page_and_the_trip_page_agrees(site, make_page, output_dir):
    c = site["client"]
    rec_id, evs = max(_events(site).items(), key=lambda kv: len(kv[1]))
    ev = next(e for e in evs if e["t_recording_s"] is not None and not e["review"]["reviewed"])
    rp = make_page(1280, 800)
    page = open_recording(rp, site, rec_id)
    row = page.locator(f'#events tr.event-row[data-event-id="{ev["id"]}"]')
    row.locator("input[name=reviewed]").check()
    expect(row.locator(".saved")).to_have_text("saved")
    row.locator("input[name=note]").fill("box opened: contents fine")
    row.locator("button[name=save-note]").click()
    expect(row.locator(".saved")).to_have_text("saved")
    stored = next(e for e in c.get(f"/api/recordings/{rec_id}/events").json() if e["id"] == ev["id"])
    assert stored["review"]["reviewed"] and stored["review"]["note"] == "box opened: contents fine"
    assert stored["review"]["reviewed_by"].startswith("user:")
    # the flags change their look: on every time chart and on the trace
    expect(page.locator(f'#fig7 .event-mark[data-id="{ev["id"]}"]')).to_have_class(re.compile(r"\breviewed\b"))
    expect(page.locator(f'#fig5 .trace-mark[data-id="{ev["id"]}"]')).to_have_class(re.compile(r"\breviewed\b"))
    expect(row).to_have_class(re.compile(r"\breviewed\b"))
    page.screenshot(path=str(output_dir / "review-05-reviewed-on-the-recording-1280x800.png"), full_page=True)
    # after a reload, and on the trip page
    page.reload()
    row = page.locator(f'#events tr.event-row[data-event-id="{ev["id"]}"]')
    expect(row.locator("input[name=reviewed]")).to_be_checked()
    expect(row.locator("input[name=note]")).to_have_value("box opened: contents fine")
    trip = rp.context.new_page()
    trip.goto(f"{site['server'].url}/#/dumps/{ev['dump_id']}/trip")
    trow = trip.locator(f'#events-table tr[data-event="{ev["id"]}"]')
    expect(trow.locator("input[name=reviewed]")).to_be_checked()
    expect(trow.locator("input[name=note]")).to_have_value("box opened: contents fine")
    # edited on the trip page, seen on the recording page (one use case, one row)
    trow.locator("input[name=note]").fill("box opened: one strap torn")
    trow.locator("button[name=save-note]").click()
    expect(trow.locator(".saved")).to_have_text("saved")
    page.reload()
    expect(page.locator(f'#events tr.event-row[data-event-id="{ev["id"]}"] input[name=note]')).to_have_value(
        "box opened: one strap torn"
    )
    # a viewer sees the mark and the note, and nothing to change
    vp = _viewer_page(make_page, site)
    vpage = open_recording(vp, site, rec_id)
    vrow = vpage.locator(f'#events tr.event-row[data-event-id="{ev["id"]}"]')
    expect(vrow.locator(".review-state")).to_have_text("✓ reviewed")
    expect(vrow.locator(".review-note")).to_have_text("box opened: one strap torn")
    assert vpage.locator("#events input, #events button[name=save-note]").count() == 0
    vpage.goto(f"{site['server'].url}/#/dumps/{ev['dump_id']}/trip")
    expect(vpage.locator(f'#events-table tr[data-event="{ev["id"]}"] .review-state')).to_have_text("✓ reviewed")
    assert vpage.locator("#events-table input[name=reviewed]").count() == 0
    # the server refuses a viewer's review all the same
    with httpx_client(site, vp) as vc:
        assert vc.put(f"/api/events/{ev['id']}/review", json={"reviewed": False, "note": ""}).status_code == 403
    assert rp.outside_requests() == [] and rp.errors == [] and vp.errors == []


def httpx_client(site, rp):
    import httpx

    cookies = {ck["name"]: ck["value"] for ck in rp.context.cookies()}
    return httpx.Client(base_url=site["server"].url, cookies=cookies, timeout=60)


def test_events_on_the_trace_select_them_and_the_camera_goes_to_the_box(site, make_page, output_dir):
    rec_id, evs = max(_events(site).items(), key=lambda kv: len(kv[1]))
    placed = [e for e in evs if e["t_recording_s"] is not None]
    rp = make_page(1280, 800)
    page = open_recording(rp, site, rec_id)
    page.wait_for_function(f"() => document.querySelector('#events')?.dataset.count === '{len(evs)}'")
    marks = page.locator("#fig5 .trace-mark")
    expect(marks).to_have_count(len(placed))
    # each flag sits on the trace where the track is at the event's time
    where = page.evaluate(
        """() => { const r = window.mrec.recording, u = r.trace.u;
          return [...document.querySelectorAll('#fig5 .trace-mark')].map((el) => {
            const m = r.group.marks.find((x) => String(x.id) === el.dataset.id);
            return { id: Number(el.dataset.id), left: parseFloat(el.style.left), top: parseFloat(el.style.top),
                     letter: el.querySelector('.flag').textContent, t_s: m.t_s }; }); }"""
    )
    for m in where:
        e = next(x for x in placed if x["id"] == m["id"])
        assert m["letter"] == {"shock": "S", "drop": "D", "tilt": "T"}[e["kind"]]
        assert m["t_s"] == pytest.approx(_key_time(e))
        xy = page.evaluate(
            """(t) => { const r = window.mrec.recording, tt = r.group.charts[0].data[0]; let best = 0;
              for (let i = 1; i < tt.length; i++) if (Math.abs(tt[i] - t) < Math.abs(tt[best] - t)) best = i;
              const p = r.trace.shownAt(best); return [r.trace.u.valToPos(p.east, 'x'), r.trace.u.valToPos(p.north, 'y')]; }""",
            m["t_s"],
        )
        assert m["left"] == pytest.approx(xy[0], abs=0.5) and m["top"] == pytest.approx(xy[1], abs=0.5)
    ev = next((e for e in placed if e["struck_face"]), placed[0])
    flag = page.locator(f'#fig5 .trace-mark[data-id="{ev["id"]}"] .flag')
    flag.hover()
    tip = page.locator(f'#fig5 .trace-mark[data-id="{ev["id"]}"] .tip')
    expect(tip).to_be_visible()
    assert ev["kind"] in tip.inner_text() and ev["severity"] in tip.inner_text()
    # the 3D client is connected before the click, so its camera is the one that moves
    session = _session_for(site["server"], rec_id)
    wait_until(lambda: session is not None and len(session.server.get_clients()) > 0, "the viser client", page)
    key = _select_and_rest(page, flag, ev)
    expect(page.locator(f'#fig5 .trace-mark[data-id="{ev["id"]}"]')).to_have_class(re.compile(r"\bselected\b"))
    wait_until(lambda: abs(session.scene.t_s - key) < 0.05, "the 3D view at the event", page)
    wait_until(lambda: session.scene.highlighted_face == ev["struck_face"], "the struck face", page)
    # the camera came to the box: it looks at the model from a few model lengths, not the whole track
    import numpy as np

    from backend.viewer.scene import FOCUS_DISTANCE_MODEL_LENGTHS

    (client,) = session.server.get_clients().values()
    near = session.scene.model_length_m * FOCUS_DISTANCE_MODEL_LENGTHS
    wait_until(
        lambda: (
            np.allclose(client.camera.look_at, session.scene.vehicle.position, atol=1e-3)
            and abs(np.linalg.norm(np.asarray(client.camera.position) - client.camera.look_at) - near) < 0.01 * near
        ),
        "the camera at the box",
        page,
    )
    assert near < 0.6 * session.scene.overview_distance_m  # much closer than the first view of the whole track
    page.screenshot(path=str(output_dir / "review-06-event-from-the-trace-1280x800.png"))
    assert rp.outside_requests() == [] and rp.errors == []


def _stops_in(site, rec):
    """The trip's stops with fixes that fall in this recording, on its clock (the API's)."""
    trip = site["client"].get(f"/api/recordings/{rec['id']}/trip").json()
    seg = next(s for s in trip["segments"] if s["recording_id"] == rec["id"])
    out = []
    for st in trip["stops"]:
        a, b = max(st["start_s"], seg["start_s"]), min(st["end_s"], seg["end_s"])
        if st["n_fixes"] and b - a > 10:
            shift = seg["t0_recording_s"] - seg["start_s"]
            out.append({**st, "from_s": a + shift, "to_s": b + shift})
    return out


def test_at_rest_the_trace_and_the_3d_track_are_the_stops_one_position_not_gps_noise(site, make_page, output_dir):
    import numpy as np

    with_stops = [(r, s) for r in site["recordings"] if (s := _stops_in(site, r))]
    assert with_stops, "the storage box stands still with GPS on (its stops have fixes)"
    rec, stops = max(with_stops, key=lambda rs: sum(s["to_s"] - s["from_s"] for s in rs[1]))
    c = site["client"]
    raw = c.get(f"/api/recordings/{rec['id']}/series", params={"fields": "east_m,north_m"}).json()  # every sample
    rp = make_page(1280, 800)
    page = open_recording(rp, site, rec["id"])
    page.wait_for_function("() => document.querySelector('#fig5')?.dataset.stops !== undefined")
    shown = page.evaluate("window.mrec.recording.stops()")
    assert len(shown) == len(stops)
    drawn_e, drawn_n = (np.array(v, dtype=float) for v in page.evaluate("window.mrec.recording.trace.u.data[1]"))
    # the page's points (MinMax-LTTB picks) are samples of the full series: the fixes at those times
    t = np.array(page.evaluate("window.mrec.recording.group.charts[0].data[0]"), float)
    idx = np.searchsorted(raw["t_s"], t)
    np.testing.assert_array_equal(np.asarray(raw["t_s"])[idx], t)
    east = np.array(raw["series"]["east_m"], dtype=float)[idx]
    north = np.array(raw["series"]["north_m"], dtype=float)[idx]
    fixed = np.isfinite(east) & np.isfinite(north)
    for st, got in zip(stops, shown, strict=True):
        inside = (t >= st["from_s"]) & (t <= st["to_s"]) & fixed
        e, n = east[inside], north[inside]
        # the fixes at rest scatter (what main drew as a scribble)...
        assert e.size > 10 and np.hypot(e - e.mean(), n - n.mean()).max() > 0.5
        # ...the trace draws them as the one averaged position, with the API's spread as the circle
        assert np.ptp(drawn_e[inside]) == 0 and np.ptp(drawn_n[inside]) == 0
        assert got["spread_m"] == pytest.approx(st["spread_m"])
        assert np.hypot(got["east"] - e.mean(), got["north"] - n.mean()) < max(3 * st["spread_m"], 1.0)
    moving = fixed & ~np.any([(t >= s["from_s"]) & (t <= s["to_s"]) for s in stops], axis=0)
    np.testing.assert_array_equal(drawn_e[moving], east[moving])  # moving: as fixed
    page.screenshot(path=str(output_dir / "review-07-stop-at-rest-1280x800.png"))
    # the 3D view's track: the same position at rest, a ring of the spread
    session = _session_for(site["server"], rec["id"])
    wait_until(lambda: session is not None, "a viewer session", page)
    track = session.scene.track
    for st, got in zip(stops, shown, strict=True):
        inside = (track.t_s >= st["from_s"]) & (track.t_s <= st["to_s"])
        assert np.ptp(track.east_m[inside]) == 0 and np.ptp(track.north_m[inside]) == 0
        assert track.east_m[inside][0] == pytest.approx(got["east"], abs=0.01)
        assert track.north_m[inside][0] == pytest.approx(got["north"], abs=0.01)
    assert [r[3] for r in track.rest_rings] == pytest.approx([s["spread_m"] for s in stops])
    assert rp.outside_requests() == [] and rp.errors == []


def test_an_admin_gives_the_dump_its_own_profile_on_the_trip_page(site, make_page, output_dir):
    c = site["client"]
    dump_id = site["recordings"][0]["dump_id"]
    before = c.get(f"/api/dumps/{dump_id}/trip").json()
    rp = make_page(1280, 800)
    page = rp.page
    page.goto(f"{site['server'].url}/#/dumps/{dump_id}/trip")
    profile = page.locator("[data-testid=profile]")
    expect(profile.locator(".profile-name")).to_have_text(before["profile"]["name"])
    expect(profile.locator(".profile-source")).to_have_attribute("data-source", before["profile_source"])
    other = "robust" if before["profile"]["name"] != "robust" else "fragile"
    try:
        page.wait_for_function("() => document.querySelector('select[name=dump-profile]')?.dataset.ready === 'true'")
        page.select_option("select[name=dump-profile]", other)
        expect(profile.locator(".profile-name")).to_have_text(other)
        expect(profile.locator(".profile-source")).to_have_attribute("data-source", "dump")
        expect(profile.locator(".profile-source")).to_contain_text(f"its board's: {before['board_profile']}")
        after = c.get(f"/api/dumps/{dump_id}/trip").json()
        assert after["profile"]["name"] == other and after["detected_at"] == before["detected_at"]
        # the table shows the events graded for it
        for e in after["events"]:
            expect(page.locator(f'#events-table tr[data-event="{e["id"]}"]')).to_have_attribute(
                "data-severity", e["severity"]
            )
        page.screenshot(path=str(output_dir / "review-08-dump-profile-1280x800.png"))
        # back to the board's, and a viewer sees which applies but cannot change it
        page.select_option("select[name=dump-profile]", "")
        expect(profile.locator(".profile-source")).to_have_attribute("data-source", before["profile_source"])
        vp = _viewer_page(make_page, site)
        vp.page.goto(f"{site['server'].url}/#/dumps/{dump_id}/trip")
        expect(vp.page.locator("[data-testid=profile] .profile-name")).to_have_text(before["profile"]["name"])
        assert vp.page.locator("select[name=dump-profile]").count() == 0
    finally:
        c.patch(f"/api/dumps/{dump_id}", json={"clear_transport_profile": True})
    assert rp.outside_requests() == [] and rp.errors == []
