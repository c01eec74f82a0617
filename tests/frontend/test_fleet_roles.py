"""Issue 10.1: each page decides by the role in the fleet of what it shows, as the server does.
One user is operator in fleet A (the storage box) and viewer in fleet B (board 2002); another
is admin in A and viewer in B. In a real Chromium they walk both fleets' fleet, board,
recording and trip pages: A's pages offer what their role there allows, B's none of it (the
server would answer 403). Then the storage box moves to B, and its pages follow it."""

from __future__ import annotations

import httpx
import pytest
from backend_testkit import make_dump
from frontend_testkit import fused_site, upload, wait_job
from playwright.sync_api import expect

from backend.api.common import SESSION_COOKIE
from backend.permissions import Actor
from backend.usecases import accounts

pytestmark = pytest.mark.browser

OTHER_SERIAL = 2002


@pytest.fixture(scope="module")
def site(storage_box_fused, tmp_path_factory):
    """Fleet 1 (A) with the fused storage box, fleet B with board 2002's small dump; mia is
    operator in A and viewer in B, ada admin in A and viewer in B."""
    with fused_site(storage_box_fused, tmp_path_factory.mktemp("data"), worker=True) as s:
        application, cli = s["server"].application, Actor.cli()
        b = accounts.create_fleet(application, cli, "nordwerk")
        cookies = {}
        for name, role_a, role_b in (("mia", "operator", "viewer"), ("ada", "admin", "viewer"), ("bea", None, "admin")):
            accounts.add_user(application, cli, name, None)
            if role_a:
                accounts.set_member(application, cli, 1, name, role_a)
            accounts.set_member(application, cli, b["id"], name, role_b)
            cookies[name] = {SESSION_COOKIE: accounts.open_session(application, cli, name)}
        application.store.boards.get_or_create(OTHER_SERIAL, b["id"])
        headers = {"Origin": s["server"].url}
        with httpx.Client(base_url=s["server"].url, timeout=120, cookies=cookies["bea"], headers=headers) as c:
            body = upload(c, make_dump(serial=OTHER_SERIAL, segments=(300,), seed=7), "other.bin")
            assert wait_job(c, body["job"]["id"], s["worker"])["state"] == "done"
            other_dump = c.get(f"/api/dumps/{body['dump']['id']}").json()
        box_dump = s["client"].get(f"/api/dumps/{s['dump_id']}").json()
        assert other_dump["fleet_id"] == b["id"] and box_dump["fleet_id"] == 1
        yield {**s, "cookies": cookies, "fleet_b": b["id"], "box": box_dump, "other": other_dump}


def _page(site, make_page, who: str):
    rp = make_page(1280, 900, signed_in=False)
    rp.context.add_cookies(
        [{"name": k, "value": v, "url": site["server"].url} for k, v in site["cookies"][who].items()]
    )
    rp.stacks = []
    rp.page.on("pageerror", lambda e: rp.stacks.append(e.stack or ""))
    return rp


def _board(page, site, serial: int) -> None:
    page.goto(f"{site['server'].url}/#/boards/{serial}")
    page.locator("#calibrations").wait_for()


def _recording(rp, site, rec_id: int) -> None:
    page = rp.page
    page.goto(f"{site['server'].url}/#/recordings/{rec_id}")
    page.wait_for_function("(id) => window.mrec?.recording?.id === id", arg=rec_id)
    page.locator(".exports").wait_for()
    page.locator(".uplot").first.wait_for()
    rp.wait_requests_answered()  # the page's last requests answered before it is left


def _trip(page, site, dump_id: int) -> None:
    page.goto(f"{site['server'].url}/#/dumps/{dump_id}/trip")
    page.wait_for_function("() => window.mrec && window.mrec.trip && window.mrec.trip.map.basemap")
    page.locator("#events-table tbody").wait_for(state="attached")


def _box_serial(site) -> int:
    return site["box"]["board_serial"]


def test_an_operator_of_one_fleet_and_viewer_of_another_gets_each_fleets_controls(site, make_page):
    rp = _page(site, make_page, "mia")
    page = rp.page
    box, other = site["box"], site["other"]
    page.goto(site["server"].url + "/#/")
    page.locator(f'tr[data-board="{OTHER_SERIAL}"]').wait_for()
    expect(page.locator(f'tr[data-board="{_box_serial(site)}"]')).to_be_visible()
    expect(page.locator("#upload-button")).to_be_visible()  # an upload goes to its board's fleet
    expect(page.locator("input[data-pitot]")).to_have_count(0)  # an admin's switch, in no fleet of hers

    # fleet A: she is an operator there
    _board(page, site, _box_serial(site))
    expect(page.locator("#calibrations label.button")).to_be_visible()
    expect(page.locator("#board-edit")).to_be_hidden()
    _recording(rp, site, box["recording_ids"][0])
    expect(page.locator("#share-button")).to_be_visible()
    _trip(page, site, box["id"])
    assert page.locator("#events-table tbody tr[data-event]").count() > 0, "the storage box's trip has events"
    expect(page.locator("#events-table input[name=reviewed]").first).to_be_visible()
    expect(page.locator("select[name=dump-profile]")).to_have_count(0)

    # fleet B: she is a viewer there, so nothing the server would refuse
    _board(page, site, OTHER_SERIAL)
    expect(page.locator("#calibrations label.button")).to_be_hidden()
    expect(page.locator("#board-edit")).to_be_hidden()
    expect(page.locator("#calibrations")).to_have_class("panel read-only")
    _recording(rp, site, other["recording_ids"][0])
    expect(page.locator("#share-button")).to_have_count(0)
    expect(page.locator(".exports a[download]").first).to_be_visible()  # a viewer exports
    _trip(page, site, other["id"])
    expect(page.locator("#events-table input[name=reviewed]")).to_have_count(0)

    # the storage box moves to B: its pages follow it (the server now refuses her there too)
    accounts.move_board(site["server"].application, Actor.cli(), _box_serial(site), site["fleet_b"])
    try:
        _trip(page, site, box["id"])
        assert page.locator("#events-table tbody tr[data-event]").count() > 0
        expect(page.locator("#events-table input[name=reviewed]")).to_have_count(0)
        _recording(rp, site, box["recording_ids"][0])
        expect(page.locator("#share-button")).to_have_count(0)
        _board(page, site, _box_serial(site))
        expect(page.locator("#calibrations label.button")).to_be_hidden()
    finally:
        accounts.move_board(site["server"].application, Actor.cli(), _box_serial(site), 1)
    assert rp.errors == [], (rp.errors, rp.stacks)
    assert rp.outside_requests() == [], rp.outside_requests()


def test_an_admin_of_one_fleet_edits_its_boards_and_dumps_only(site, make_page):
    rp = _page(site, make_page, "ada")
    page = rp.page
    page.goto(site["server"].url + "/#/")
    page.locator(f'tr[data-board="{OTHER_SERIAL}"]').wait_for()
    # the pitot switch per row: on A's board, not on B's
    expect(page.locator(f'tr[data-board="{_box_serial(site)}"] input[data-pitot]')).to_have_count(1)
    expect(page.locator(f'tr[data-board="{OTHER_SERIAL}"] input[data-pitot]')).to_have_count(0)
    expect(page.locator('[data-nav="admin"]')).to_be_visible()

    _board(page, site, _box_serial(site))
    expect(page.locator("#board-edit")).to_be_visible()
    _board(page, site, OTHER_SERIAL)
    expect(page.locator("#board-edit")).to_be_hidden()
    expect(page.locator("#calibrations label.button")).to_be_hidden()

    _trip(page, site, site["box"]["id"])
    expect(page.locator("select[name=dump-profile]")).to_have_count(1)
    _trip(page, site, site["other"]["id"])
    expect(page.locator("select[name=dump-profile]")).to_have_count(0)
    assert rp.errors == [], (rp.errors, rp.stacks)
    assert rp.outside_requests() == [], rp.outside_requests()
