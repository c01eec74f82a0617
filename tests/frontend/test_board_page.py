"""A board's page in Chromium (issue 12.2): its calibration status, history with fit figures,
the drift charts, installing a calibration file by upload, comparing two versions, rolling back
(the board's dump reprocessed), editing the name, and its recordings marked uncalibrated where
they are. A real server on 127.0.0.1 with a real SQLite file; no request leaves 127.0.0.1."""

from __future__ import annotations

import json

import pytest
from frontend_testkit import fused_site, upload, wait_until

from fusion.calibration import Calibration

pytestmark = pytest.mark.browser


def _calibration(serial: int, scale: float, bias: float) -> dict:
    cal = json.loads(Calibration.identity(serial).to_json())
    cal["acc"]["J"] = [[scale, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    cal["acc"]["E"] = [bias, 0.0, 0.0]
    cal["notes"] = {"accel": {"residual_deg": [0.01, 0.02, 0.05]}, "mag": {"residual_rms_ut": 0.61}}
    return cal


@pytest.fixture(scope="module")
def site(car_dump_fused, tmp_path_factory):
    """The car figure-eight fused once a session (frontend/conftest.py), on this module's copy,
    with a real `mrec worker` for the reprocessing a roll back queues."""
    with fused_site(car_dump_fused, tmp_path_factory.mktemp("data"), worker=True) as s:
        yield s


def test_board_page_history_install_compare_roll_back(site, make_page, tmp_path):
    server = site["server"]
    with server.client() as c:
        serial = c.get(f"/api/dumps/{site['dump_id']}").json()["board_serial"]
        rp = make_page()
        page = rp.page
        page.goto(f"{server.url}/#/")  # the fleet list links each board's page
        page.click(f'#boards-table tr[data-board="{serial}"] a.board-page')
        page.wait_for_selector("[data-testid=calibration-status]")
        assert page.url.endswith(f"#/boards/{serial}")
        assert "never calibrated" in page.inner_text("[data-testid=calibration-status]")
        assert "uncalibrated" in page.inner_text("#board-recordings-table")

        for i, (scale, bias) in enumerate(((1.002, 0.04), (1.005, 0.01))):
            path = tmp_path / f"cal-{i}.json"
            path.write_text(json.dumps(_calibration(serial, scale, bias)))
            page.set_input_files("#calibration-file", str(path))
            wait_until(lambda i=i: f"installed as v{i + 1}" in page.inner_text(".install-status"), "install", page)
        wait_until(lambda: page.locator("#calibration-table tbody tr").count() == 2, "two versions", page)
        assert page.inner_text("[data-testid=calibration-status]") == "calibrated"
        top = page.inner_text("#calibration-table tbody tr:first-child")
        assert "v2" in top and "current" in top and "0.050 °" in top and "0.61 µT" in top and "1.00500" in top
        page.wait_for_selector("[data-testid=drift-scale] canvas")
        page.wait_for_selector("[data-testid=drift-bias] canvas")

        not_json = tmp_path / "notes.json"
        not_json.write_text("this is not JSON")
        page.set_input_files("#calibration-file", str(not_json))
        wait_until(lambda: "is not a JSON calibration file" in page.inner_text(".install-status"), "refusal", page)

        page.check('input[name=compare][value="1"]')
        page.check('input[name=compare][value="2"]')
        page.wait_for_selector("#comparison")
        assert "0.003000" in page.inner_text("#comparison")

        page.once("dialog", lambda d: d.accept())
        page.click('button.roll-back[data-version="1"]')
        wait_until(lambda: "current again as v3" in page.inner_text(".install-status"), "roll back", page)
        assert "1 dump(s) queued" in page.inner_text(".install-status")
        wait_until(lambda: page.locator("#calibration-table tbody tr").count() == 3, "three versions", page)
        assert "roll back to version 1" in page.inner_text("#calibration-table tbody tr:first-child")
        assert c.get(f"/api/boards/{serial}").json()["calibration_version"] == 3

        page.fill("#board-edit input[name=name]", "Truck 7")
        page.click("#board-edit button[type=submit]")
        wait_until(lambda: page.inner_text("#board-edit .saved") == "Saved.", "saved", page)
        assert c.get(f"/api/boards/{serial}").json()["name"] == "Truck 7"
        assert "Truck 7" in page.inner_text("#board-head h2")

        page.goto(f"{server.url}/#/boards/999")
        page.wait_for_selector("text=No board 999")
        assert rp.outside_requests() == [] and rp.errors == []


def test_an_admin_sets_the_fleets_calibration_interval_and_its_boards_are_flagged(
    server, make_page, dump_image, settings
):
    """Issue 12.2: the admin page sets the fleet's interval; the fleet list and the board page
    flag a board whose calibration is older than it."""
    import re
    import sqlite3
    from datetime import UTC, datetime, timedelta

    from playwright.sync_api import expect

    with server.client() as c:
        serial = upload(c, dump_image, "board.bin")["dump"]["board_serial"]
        assert c.put(f"/api/boards/{serial}/calibration", json=_calibration(serial, 1.002, 0.04)).is_success
    made = (datetime.now(UTC) - timedelta(days=60)).isoformat().replace("+00:00", "Z")
    with sqlite3.connect(settings.db_path) as db:  # installed 60 days ago
        db.execute("UPDATE calibrations SET created_at = ?", [made])
    rp = make_page()
    page = rp.page
    page.goto(f"{server.url}/#/")
    row = page.locator(f'#boards-table tr[data-board="{serial}"]')
    expect(row).to_contain_text("calibrated v1")
    expect(row.locator("[data-testid=calibration-due]")).to_have_count(0)

    page.goto(f"{server.url}/#/admin")
    form = page.locator('[data-testid=calibration-interval][data-interval="1"]')
    expect(form.locator("input[name=days]")).to_have_value("365")
    form.locator("input[name=days]").fill("30")
    form.locator("button[type=submit]").click()
    expect(form.locator("[data-default]")).to_be_visible()  # the fleet's own now
    expect(page.locator('[data-testid=calibration-interval][data-interval="1"] input[name=days]')).to_have_value("30")

    page.goto(f"{server.url}/#/")
    expect(row.locator("[data-testid=calibration-due]")).to_have_text("calibration due (v1)")
    expect(row.locator("[data-testid=calibration-due]")).to_have_attribute("title", re.compile("every 30 days"))
    page.goto(f"{server.url}/#/boards/{serial}")
    expect(page.locator("[data-testid=calibration-status]")).to_have_text("calibration due")

    page.goto(f"{server.url}/#/admin")
    page.locator('[data-testid=calibration-interval][data-interval="1"] [data-default]').click()
    expect(page.locator('[data-testid=calibration-interval][data-interval="1"] input[name=days]')).to_have_value("365")
    page.goto(f"{server.url}/#/")
    expect(row).to_contain_text("calibrated v1")
    expect(row.locator("[data-testid=calibration-due]")).to_have_count(0)
    assert rp.outside_requests() == [] and rp.errors == []
