"""The calibration wizard in Chromium (issue 12.3): the live page of a bench board on a real pty,
"Calibrate", and the test turns the board through the six faces, the three turns and a tumble
as the page asks; the page shows each face to set down, what the board does wrong and the
field sphere's coverage, then the verdict; "Accept" installs a calibration whose J is within
2e-3 of the board's true J and reprocesses the board's dump. No request leaves 127.0.0.1."""

from __future__ import annotations

import re

import numpy as np
import pytest
from frontend_testkit import upload, wait_job
from playwright.sync_api import expect
from wizard_testkit import WIZARD_SERIAL, bench_pty_board, do_what_is_asked

from backend.settings import load_settings

pytestmark = pytest.mark.browser
GUARD_MS = 600_000  # a guard against a hang only (the fit and the first live record on a loaded machine)


@pytest.fixture
def board(tmp_path):
    b = bench_pty_board(tmp_path / "ttyMRECBENCH")
    yield b
    b.stop()


@pytest.fixture
def settings(data_dir, board):
    return load_settings(data_dir, serial_ports=(board.port_path,), lease_s=5.0)


# Where each cube side's outward normal lies in the cube's own CSS axes (frontend/css/wizard.css).
_SIDE_NORMALS_CSS = {
    "+X": (1, 0, 0),
    "-X": (-1, 0, 0),
    "+Y": (0, 0, 1),
    "-Y": (0, 0, -1),
    "+Z": (0, -1, 0),
    "-Z": (0, 1, 0),
}
_SIDES_BY_SCREEN_HEIGHT = """normals => {
  const m = new DOMMatrix(getComputedStyle(document.querySelector('[data-testid=wizard-cube]')).transform);
  const o = m.transformPoint(new DOMPoint(0, 0, 0));
  const ys = Object.entries(normals).map(([side, [x, y, z]]) => [side, m.transformPoint(new DOMPoint(x, y, z)).y - o.y]);
  ys.sort((a, b) => a[1] - b[1]);
  return ys.map(([side]) => side);
}"""


def _open_wizard(server, make_page, board):
    rp = make_page()
    page = rp.page
    page.set_default_timeout(GUARD_MS)
    page.goto(f"{server.url}/#/live")
    page.wait_for_function(
        "p => [...document.querySelectorAll('#port-select option')].some(o => o.value === p)", arg=board.port_path
    )
    page.select_option("#port-select", board.port_path)
    page.click("#connect-btn")
    expect(page.locator("#st-state")).to_have_text("connected", timeout=GUARD_MS)
    page.click("[data-testid=calibrate]")
    expect(page.locator("[data-testid=calibration-wizard]")).to_be_visible(timeout=GUARD_MS)
    return rp


def test_the_cube_turns_with_the_posed_board(server, make_page, board):
    """The cube's transform follows the bench board's pose: the side up on the screen is the
    board's face up, the side at the bottom the face down (marked "now"), and the side the
    wizard asks to set down is highlighted. Stop is disabled while the wizard runs."""
    rp = _open_wizard(server, make_page, board)
    page = rp.page
    top_and_bottom = lambda: (lambda s: (s[0], s[-1]))(page.evaluate(_SIDES_BY_SCREEN_HEIGHT, _SIDE_NORMALS_CSS))  # noqa: E731
    page.wait_for_function(f"n => ({_SIDES_BY_SCREEN_HEIGHT})(n)[0] === '+Z'", arg=_SIDE_NORMALS_CSS)
    for face, up_side, down_side in (("+x", "+X", "-X"), ("-y", "-Y", "+Y"), ("+z", "+Z", "-Z")):
        board.board.pose(face)
        page.wait_for_function(f"n => ({_SIDES_BY_SCREEN_HEIGHT})(n)[0] === '{up_side}'", arg=_SIDE_NORMALS_CSS)
        assert board.board.wait_motion(timeout=GUARD_MS / 1000)
        page.wait_for_function(f"n => ({_SIDES_BY_SCREEN_HEIGHT})(n)[0] === '{up_side}'", arg=_SIDE_NORMALS_CSS)
        assert top_and_bottom() == (up_side, down_side)
        expect(page.locator(f'.cube-side[data-side="{down_side}"]')).to_have_class(re.compile(r"\bnow\b"))
    # the first face (+Z up) ticked off by itself; the next asks to set the +Z side down
    expect(page.locator('.cube-side[data-side="+Z"]')).to_have_class(re.compile(r"\btarget\b"))
    expect(page.locator(".cube-side.target")).to_have_count(1)
    # the wizard owns the stream: Stop (and Start, Download flash) wait until it is cancelled
    expect(page.locator("[data-testid=stop]")).to_be_disabled()
    expect(page.locator("[data-testid=stop]")).to_have_attribute("title", re.compile("cancel the calibration"))
    page.click("[data-testid=wizard-cancel]")
    expect(page.locator("[data-testid=wizard-instruction]")).to_have_text("")
    expect(page.locator("[data-testid=stop]")).to_be_enabled()
    page.click("[data-testid=stop]")
    expect(page.locator("#st-rate")).to_have_text("stopped")
    assert rp.outside_requests() == [] and rp.errors == []


def test_the_wizard_calibrates_the_live_board(server, worker, make_page, board):
    with server.client() as c:
        body = upload(c, board.flash_image(timeout=120), "bench.bin")  # fused meanwhile
        rp = _open_wizard(server, make_page, board)
        page = rp.page
        expect(page.locator("[data-testid=wizard-instruction]")).to_contain_text(
            "−Z face (+Z pointing up)", timeout=GUARD_MS
        )
        sid = c.get("/api/live/sessions").json()[0]["id"]
        state = lambda: c.get(f"/api/live/sessions/{sid}/calibration").json()  # noqa: E731

        # the first face ticks off by itself (the board lies on +Z); the next finds it on the wrong face
        expect(page.locator("[data-testid=wizard-message]")).to_contain_text("wrong face: +Z is up", timeout=GUARD_MS)
        expect(page.locator('.cube-side[data-face="z_down"]')).to_have_class(
            re.compile(r"\btarget\b"), timeout=GUARD_MS
        )
        expect(page.locator('.cube-side[data-face="z_up"]')).to_have_class(
            re.compile(r"\bnow\b.*\bdone\b"), timeout=GUARD_MS
        )
        expect(page.locator("[data-testid=wizard-steps] li.done")).to_have_count(1, timeout=GUARD_MS)

        s = do_what_is_asked(board, state)
        expect(page.locator("[data-testid=wizard-coverage]")).to_contain_text("% of the field sphere", timeout=GUARD_MS)
        expect(page.locator("[data-testid=wizard-accept]")).to_be_visible(timeout=GUARD_MS)
        assert s["state"] in ("fitting", "ready")
        expect(page.locator("[data-testid=wizard-steps] li.done")).to_have_count(10, timeout=GUARD_MS)
        verdict = page.locator("[data-testid=wizard-verdict]")
        expect(verdict).to_contain_text("the datasheet's nominal values", timeout=GUARD_MS)
        expect(verdict.locator('tr[data-part="acc"]')).to_contain_text("good", timeout=GUARD_MS)
        assert c.get(f"/api/boards/{WIZARD_SERIAL}").json()["calibration_version"] is None

        assert wait_job(c, body["job"]["id"], worker)["state"] == "done"  # else the reprocess joins its queued job
        page.click("[data-testid=wizard-accept]")
        expect(page.locator("[data-testid=wizard-result]")).to_contain_text(
            "Installed as version 1; 1 dump(s) queued", timeout=GUARD_MS
        )
        cal = c.get(f"/api/boards/{WIZARD_SERIAL}/calibration").json()["calibration"]
        assert np.abs(np.array(cal["acc"]["J"]) - board.board.true_errors.acc_J).max() < 2e-3
        job_id = state()["installed"]["job_ids"][0]
        assert wait_job(c, job_id, worker)["state"] == "done"
        assert c.get(f"/api/jobs/{job_id}").json()["reason"] == "calibration"
        page.click("[data-testid=wizard-result] a")
        expect(page.locator("[data-testid=calibration-status]")).to_have_text("calibrated", timeout=GUARD_MS)
        assert rp.outside_requests() == [] and rp.errors == []
