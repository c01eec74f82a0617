"""Issue 10.1: a dump goes into its board's fleet, so an upload of a board of another fleet is
refused unless the uploader has the role there; the refused file is kept as uploaded with
the uploader's fleet's rejected uploads, which only that fleet's admins see. A real server on
127.0.0.1 and a real SQLite file."""

from __future__ import annotations

import hashlib

import httpx
import pytest
from backend_testkit import make_dump, upload
from server_testkit import ServerThread

from backend.api.common import SESSION_COOKIE
from backend.permissions import Actor
from backend.usecases import accounts


def _person(application, name: str, roles: dict[int, str]) -> dict[str, str]:
    """A user with these roles ({fleet id: role}) and the cookies of a session of theirs."""
    cli = Actor.cli()
    accounts.add_user(application, cli, name, None)
    for fleet_id, role in roles.items():
        accounts.set_member(application, cli, fleet_id, name, role)
    return {SESSION_COOKIE: accounts.open_session(application, cli, name)}


@pytest.fixture
def site(settings):
    """Fleet 1 ("default") with board 1001's dump; fleet 2 ("nordwerk") with olga, its admin,
    and pia, an operator of both fleets."""
    with ServerThread(settings) as srv:
        application = srv.application
        first = make_dump(serial=1001, segments=(300,))
        with srv.client() as admin:
            assert upload(admin, first).status_code == 201
        other = accounts.create_fleet(application, Actor.cli(), "nordwerk")["id"]
        people = {
            "olga": _person(application, "olga", {other: "admin"}),
            "pia": _person(application, "pia", {other: "operator", 1: "operator"}),
        }
        clients = {name: httpx.Client(base_url=srv.url, timeout=60, cookies=c) for name, c in people.items()}
        clients["admin"] = srv.client()
        try:
            yield {"server": srv, "settings": settings, "first": first, "other": other, **clients}
        finally:
            for c in clients.values():
                c.close()


def _kept(settings, data: bytes) -> bytes:
    """The bytes rejected/ keeps for this content (exactly one file)."""
    sha = hashlib.sha256(data).hexdigest()
    (path,) = [p for p in settings.rejected_dir.rglob("*") if p.is_file() and sha in p.name]
    return path.read_bytes()


def test_a_dump_of_another_fleets_board_is_refused_and_kept_for_the_uploaders_admins(site):
    olga, admin, settings = site["olga"], site["admin"], site["settings"]
    dumps_before = admin.get("/api/dumps").json()
    jobs_before = admin.get("/api/jobs").json()

    new_bytes = make_dump(serial=1001, segments=(200,), seed=7)  # a new dump of fleet 1's board
    for data, name in ((new_bytes, "board1001.bin"), (site["first"], "copy.bin")):  # and the same bytes again
        r = upload(olga, data, name)
        assert r.status_code == 403, r.text
        error = r.json()["error"]
        assert error["code"] == "not_your_board"
        assert "fleet" in error["message"] and "default" not in r.text
        assert set(r.json()) == {"error"} and "sha256" not in r.text, "no other fleet's dump in the answer"
        assert _kept(settings, data) == data, "kept exactly as uploaded"

    assert admin.get("/api/dumps").json() == dumps_before, "nothing stored in fleet 1"
    assert admin.get("/api/jobs").json() == jobs_before, "nothing queued"
    assert olga.get("/api/dumps").json() == []

    theirs = olga.get("/api/dumps/rejected").json()
    assert sorted(r["filename"] for r in theirs) == ["board1001.bin", "copy.bin"]
    assert {r["fleet_id"] for r in theirs} == {site["other"]} and {r["code"] for r in theirs} == {"not_your_board"}
    assert admin.get("/api/dumps/rejected").json() == [], "another fleet's refused uploads are not shown"

    # a non-dump uploaded by fleet 1's admin is fleet 1's alone
    assert upload(admin, b"not a dump\n" * 50, "notes.txt").status_code == 422
    assert [r["filename"] for r in admin.get("/api/dumps/rejected").json()] == ["notes.txt"]
    assert len(olga.get("/api/dumps/rejected").json()) == 2
    # the same refused bytes in two fleets: one row each, one file
    assert upload(olga, b"not a dump\n" * 50, "notes.txt").status_code == 422
    assert len(olga.get("/api/dumps/rejected").json()) == 3
    assert [r["times_received"] for r in admin.get("/api/dumps/rejected").json()] == [1]


def test_an_uploader_with_the_role_in_the_boards_fleet_stores_it_there(site):
    pia, olga = site["pia"], site["olga"]
    r = upload(pia, make_dump(serial=1001, segments=(200,), seed=8))
    assert r.status_code == 201, r.text
    assert site["admin"].get(f"/api/dumps/{r.json()['dump']['id']}").status_code == 200, "in the board's fleet 1"
    assert olga.get(f"/api/dumps/{r.json()['dump']['id']}").status_code == 404

    r = upload(olga, make_dump(serial=2002, segments=(200,), seed=9))  # a board never seen: olga's fleet
    assert r.status_code == 201, r.text
    assert [d["id"] for d in olga.get("/api/dumps").json()] == [r.json()["dump"]["id"]]
    assert site["admin"].get(f"/api/dumps/{r.json()['dump']['id']}").status_code == 404
