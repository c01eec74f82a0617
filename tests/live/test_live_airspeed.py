"""Airspeed on the live page only for a board fitted with a pitot (issue 15 item 11), in Debian's
Chromium: the simulated board (never stored, so no pitot) streams without an airspeed curve and
says why; an admin ticks "pitot fitted" on the live page and the curve appears (the board's
setting, through the API); the fleet list's board row shows the same setting and unticks it. The
page also says the board streams uncalibrated until a calibration is installed (issue 12)."""

from __future__ import annotations

import json
from pathlib import Path
from urllib.parse import urlparse

import pytest
from live_testkit import BOARD_SERIAL
from playwright.sync_api import expect

from fusion.calibration import Calibration

pytestmark = pytest.mark.browser

WAIT_MS = 120_000  # a guard against hangs on 2 busy cores (expect's own default is 5 s), not a timing assertion
SPEED_SERIES = "() => window.mrec.live.charts.speed.series.slice(1).map((s) => s.label)"
FIELDS = json.loads((Path(__file__).resolve().parents[2] / "frontend" / "fields.json").read_text())["fields"]
SPEED, AIRSPEED = FIELDS["speed_mps"]["label"], FIELDS["airspeed_mps"]["label"]


@pytest.fixture
def page(server, browser):
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    context.add_cookies(server.browser_cookies())  # signed in as the kit's admin
    pg = context.new_page()
    pg.set_default_timeout(180_000)  # a guard against hangs on 2 busy cores, not a timing assertion
    pg.errors = []
    pg.on("pageerror", lambda exc: pg.errors.append(f"{exc}\n{exc.stack}"))
    # the console's errors too, but not Chrome's line for an answer >= 400 (a board not stored yet: 404)
    pg.on(
        "console",
        lambda m: (
            pg.errors.append(m.text) if m.type == "error" and not m.text.startswith("Failed to load resource") else None
        ),
    )
    pg.route(
        "**/*",
        lambda route: (
            route.abort() if urlparse(route.request.url).hostname not in ("127.0.0.1", None) else route.continue_()
        ),
    )
    yield pg
    context.close()


def test_live_page_shows_airspeed_only_for_a_board_with_a_pitot(page, server, client, board):
    page.goto(f"{server.url}/#/live")
    page.wait_for_function(
        "p => [...document.querySelectorAll('#port-select option')].some(o => o.value === p)", arg=board.port_path
    )
    page.select_option("#port-select", board.port_path)
    page.click("#connect-btn")
    expect(page.locator("#st-state")).to_have_text("connected", timeout=WAIT_MS)

    # a board the store has not seen: no pitot, so no airspeed curve, and the page says why
    note = page.get_by_test_id("unmeasured-note")
    expect(note).to_have_text(f"{AIRSPEED}: not measured on this board (no pitot)", timeout=WAIT_MS)
    toggle = page.get_by_test_id("pitot-toggle")
    expect(toggle).not_to_be_checked(timeout=WAIT_MS)
    assert page.evaluate(SPEED_SERIES) == [SPEED]
    # nor a calibration: the stream is fused on the datasheet's values, and the page says so (issue 12)
    expect(page.get_by_test_id("calibration")).to_have_text("uncalibrated (nominal datasheet values)", timeout=WAIT_MS)

    page.select_option("#rate-select", "50")
    page.click("#start-btn")
    expect(page.locator("#stop-btn")).to_be_enabled(timeout=WAIT_MS)  # streaming: its live recording stores the board
    expect(page.locator("#recording-link")).to_be_visible(timeout=WAIT_MS)
    assert page.errors == []
    assert page.evaluate(SPEED_SERIES) == [SPEED]  # the stream carries airspeed; it is not drawn

    # streaming stored the board: an admin says it has a pitot, from the live page
    expect(toggle).to_be_enabled(timeout=WAIT_MS)
    toggle.check()
    page.wait_for_function("() => window.mrec.live.charts.speed.series.length === 3")
    assert page.evaluate(SPEED_SERIES) == [SPEED, AIRSPEED]
    expect(note).to_have_text("", timeout=WAIT_MS)
    assert client.get(f"/api/boards/{BOARD_SERIAL}").json()["measures_airspeed"] is True
    # the new chart draws the live buffer's airspeed column: the samples already received and the new ones
    assert page.evaluate("() => window.mrec.live.charts.speed.data[2] === window.mrec.live.buffer.cols.airspeed_mps")
    page.click("#stop-btn")

    # the fleet list's board row shows the setting; unticking it there takes the curve away
    page.goto(f"{server.url}/#/")
    row_toggle = page.locator(f'#boards-table input[data-pitot="{BOARD_SERIAL}"]')
    expect(row_toggle).to_be_checked(timeout=WAIT_MS)
    row_toggle.uncheck()
    expect(row_toggle).to_be_enabled(timeout=WAIT_MS)
    assert client.get(f"/api/boards/{BOARD_SERIAL}").json()["measures_airspeed"] is False
    expect(page).to_have_url(f"{server.url}/#/", timeout=WAIT_MS)  # the switch is not a click on the row (its filter)

    cal = json.loads(Calibration.identity(BOARD_SERIAL).to_json())
    assert client.put(f"/api/boards/{BOARD_SERIAL}/calibration", json=cal).status_code == 200
    page.goto(f"{server.url}/#/live")
    expect(page.get_by_test_id("calibration")).to_have_text("v1", timeout=WAIT_MS)  # the board's calibration now
    expect(page.get_by_test_id("unmeasured-note")).to_have_text(
        f"{AIRSPEED}: not measured on this board (no pitot)", timeout=WAIT_MS
    )
    assert page.evaluate(SPEED_SERIES) == [SPEED]
    assert page.errors == []
