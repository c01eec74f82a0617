"""The dashboard in Debian's Firefox ESR (the issue asks for current Chromium and Firefox): the
fleet, a recording, and the live route; and the trip page (issue 14 section 3): its basemap drawn
by the Web Worker, its events listed, an event's click moving the time axis's cursor.

Playwright drives only its own Firefox build, which is never downloaded here, so this test
drives the stock /usr/bin/firefox-esr over WebDriver BiDi with puppeteer-core (from the npm
registry, `npm ci` in tests/frontend/firefox; no browser download). Headless Firefox on this
machine has no WebGL, so the 3D view's renderer error is the one page error allowed; the 3D
view itself is covered in Chromium by test_dashboard.py.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from frontend_testkit import fused_site

pytestmark = pytest.mark.browser

FIREFOX = Path("/usr/bin/firefox-esr")
CHECK = Path(__file__).resolve().parent / "firefox"
SERIES_QUERY = (
    "fields=east_m,north_m,lat_deg,lon_deg,speed_mps,airspeed_mps,roll_deg,pitch_deg,heading_deg,alt_m&points=3000"
)


def _sign_in_link(server) -> str:
    """A one-time sign-in link for the kit's admin (Firefox gets its own session by visiting it)."""
    from server_testkit import ADMIN

    from backend.permissions import Actor
    from backend.usecases import accounts

    return f"{server.url}/api/session/link/{accounts.sign_in_link(server.application, Actor.cli(), ADMIN)}"


@pytest.fixture(scope="module")
def site(car_dump_fused, tmp_path_factory):
    """The car figure-eight fused once a session (frontend/conftest.py), on this module's copy."""
    with fused_site(car_dump_fused, tmp_path_factory.mktemp("data")) as s:
        yield s


def _need_firefox() -> None:
    if not FIREFOX.exists() or shutil.which("node") is None or not (CHECK / "node_modules" / "puppeteer-core").exists():
        pytest.skip("Firefox ESR, node or puppeteer-core missing (`make test` installs them)")


def _walk(script: str, *args: str) -> dict:
    """Run one of the Firefox walks in tests/frontend/firefox; its last line is its JSON result."""
    run = subprocess.run(["node", str(CHECK / script), *args], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def trip_site(storage_box_fused, tmp_path_factory):
    """The simulator's storage box fused once a session (frontend/conftest.py), on this module's copy."""
    with fused_site(storage_box_fused, tmp_path_factory.mktemp("trip")) as s:
        yield s


def test_fleet_and_recording_pages_draw_in_firefox(site, output_dir):
    _need_firefox()
    server, client = site["server"], site["client"]
    rec_id = max(client.get(f"/api/dumps/{site['dump_id']}").json()["recording_ids"])
    n_served = len(client.get(f"/api/recordings/{rec_id}/series?{SERIES_QUERY}").json()["t_s"])

    result = _walk("check_dashboard.mjs", server.url, str(rec_id), str(output_dir), _sign_in_link(server))

    assert "failure" not in result, result
    assert result["fleet_links"] >= 1
    assert result["points"] == n_served and len(result["charts"]) >= 4, result
    assert all(n == n_served for n in result["charts"].values()), result["charts"]
    assert result["live"]["hash"] == "#/live" and result["live"]["state"] == "not connected", result["live"]
    assert result["live"]["charts"] == ["speed", "roll", "heading", "alt"] and result["live"]["ports"], result["live"]
    assert result["outside"] == []
    # A reload cuts the requests the page being left still has out, and Firefox (now and then,
    # under load) reports their "NetworkError when attempting to fetch resource" from that page
    # as it is torn down, after app.js's unhandledrejection handler can say it was leaving. That
    # one error, in that one step, is the browser's; any other error in any step fails the test.
    cut_by_the_reload = "NetworkError when attempting to fetch resource"
    errors = [
        (step, e)
        for step, e in zip(result["error_steps"], result["errors"])
        if "WebGL" not in e and not (step == "reload" and cut_by_the_reload in e)
    ]
    assert errors == []


def test_the_trip_page_draws_its_basemap_in_a_worker_and_an_event_click_moves_the_cursor(trip_site, output_dir):
    _need_firefox()
    server, client = trip_site["server"], trip_site["client"]
    trip = client.get(f"/api/dumps/{trip_site['dump_id']}/trip").json()
    assert len(trip["events"]) >= 2, "the storage box's trip has events to click"

    result = _walk("check_trip.mjs", server.url, str(trip_site["dump_id"]), str(output_dir), _sign_in_link(server))

    assert "failure" not in result, result
    # the basemap: the fine level around the trip, drawn on the canvas, and fetched by the worker
    # (the page's own resource timeline holds no basemap file)
    basemap = result["basemap"]
    assert basemap["level"] == "fine" and basemap["land"] > 0 and basemap["painted_px"] > 0, basemap
    assert basemap["page_fetched"] == [], basemap
    # every event of the API has its row
    assert sorted(result["rows"]) == sorted(e["id"] for e in trip["events"]) == sorted(result["events"])
    # each click selected its event (row, marker, axis mark: checked in the walk) and moved the cursor
    first, second = result["cursor_x"]
    by_id = {e["id"]: e for e in trip["events"]}
    a, b = (by_id[i] for i in result["rows"][:2])
    assert (first != second) == (a["t_s"] != b["t_s"]), result["cursor_x"]
    assert result["hash"].endswith(f"event={b['id']}"), result["hash"]
    assert result["outside"] == []
    assert result["errors"] == []
