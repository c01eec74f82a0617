"""Accounts, fleets, roles, API tokens, share links and the audit log (issue 10.1), through a
real server on 127.0.0.1 and a real SQLite file: every route refuses a request without
credentials, and the role matrix holds for a viewer, an operator, an admin, a member of
another fleet, a revoked token and an expired share link."""

from __future__ import annotations

import sqlite3

import httpx
import pytest
import websockets.sync.client
from backend_testkit import ROUTE_BODIES, all_routes, make_dump, process_queue, route_request, route_url, upload
from fastapi.routing import APIRoute, APIWebSocketRoute
from server_testkit import ServerThread
from starlette.routing import Mount
from typer.testing import CliRunner

from backend.api.common import SESSION_COOKIE
from backend.cli import EXIT_DENIED
from backend.cli import app as cli_app
from backend.permissions import Actor, actions_of
from backend.usecases import accounts

PASSWORD = "correct horse battery"

# Routes that answer without credentials: sign-in and who-am-i, signing out (harmless), the
# one-time link and a share link (their secret is the credential), health, and the catch-alls
# that only say 404/405.
OPEN = {
    ("GET", "/api/health"),
    ("GET", "/api/session"),
    ("POST", "/api/session"),
    ("DELETE", "/api/session"),
    ("GET", "/api/session/link/{secret}"),
    ("GET", "/share/{secret}"),
    ("GET", "/viewer/"),  # a static asset: viser's client page (its data comes over the refused WebSocket)
}
BODIES = {**ROUTE_BODIES, ("POST", "/api/session"): {"name": "admin", "password": "wrong password"}}


def _user(application, name: str, fleet_id: int, role: str) -> dict[str, str]:
    """A user with `role` in the fleet, and the cookies of a session of theirs."""
    cli = Actor.cli()
    if application.store.accounts.find_user(name) is None:
        accounts.add_user(application, cli, name, None)
    accounts.set_member(application, cli, fleet_id, name, role)
    return {SESSION_COOKIE: accounts.open_session(application, cli, name)}


@pytest.fixture
def site(settings):
    """Fleet 1 (default) with board 1001's dump, fleet 2 (other) with board 2002's, and a
    viewer, an operator and an admin of fleet 1 plus an admin of fleet 2."""
    with ServerThread(settings) as srv:
        application = srv.application
        with srv.client() as admin:
            first = upload(admin, make_dump(serial=1001, segments=(300,))).json()
        other = accounts.create_fleet(application, Actor.cli(), "other")
        people = {
            "admin": srv.cookies,
            "viewer": _user(application, "vera", 1, "viewer"),
            "operator": _user(application, "otto", 1, "operator"),
            "outsider": _user(application, "olga", other["id"], "admin"),
        }
        with httpx.Client(base_url=srv.url, timeout=60, cookies=people["outsider"]) as c:
            second = upload(c, make_dump(serial=2002, segments=(300,), seed=5)).json()
        assert process_queue(settings) == 2
        with srv.client() as c:
            (rec1,) = c.get("/api/recordings").json()
        yield {
            "server": srv,
            "people": people,
            "dump1": first["dump"],
            "job1": first["job"],
            "dump2": second["dump"],
            "rec1": rec1,
        }


def _as(site, who: str) -> httpx.Client:
    return httpx.Client(base_url=site["server"].url, timeout=60, cookies=site["people"][who])


def test_every_route_without_credentials_is_refused_with_401(settings):
    """app.routes, the WebSockets too: without a session, token or share link each one is 401
    (a WebSocket closes with 4401), except sign-in, health, static files and share-link reads."""
    with ServerThread(settings, signed_in=False) as srv, httpx.Client(base_url=srv.url, timeout=60) as c:
        routes = all_routes(srv.app)
        http = [(m, r.path, r.name) for r in routes if isinstance(r, APIRoute) for m in sorted(r.methods - {"HEAD"})]
        assert len(http) >= 40
        checked = 0
        for method, path, name in http:
            r = route_request(c, method, path, BODIES)
            if name == "unrouted":  # the catch-alls (backend/app.py): nothing there, 404 or 405
                assert r.status_code in (404, 405), (method, path, r.status_code)
            elif (method, path) in OPEN:
                assert r.status_code in (200, 204, 401, 404), (method, path, r.status_code)
            else:
                assert r.status_code == 401, (method, path, r.status_code, r.text)
                assert r.json()["error"]["code"] == "unauthorized"
                checked += 1
        assert checked >= 35
        assert c.get("/api/session").json()["kind"] == "anonymous"
        assert c.post("/api/session", json=BODIES[("POST", "/api/session")]).status_code == 401
        assert c.get("/share/" + "x" * 43).status_code == 404
        # static assets are public: the sign-in page has to load
        assert [r for r in routes if isinstance(r, Mount)] and c.get("/signin.html").status_code == 200
        assert c.get("/js/signin.js").status_code == 200
        sockets = [r.path for r in routes if isinstance(r, APIWebSocketRoute)]
        assert len(sockets) >= 3
        for path in sockets:
            with websockets.sync.client.connect(srv.ws_url + route_url(path), open_timeout=60) as ws:
                with pytest.raises(websockets.exceptions.ConnectionClosed) as closed:
                    ws.recv(timeout=60)
            assert closed.value.rcvd.code == 4401, path
        assert not list((settings.data_dir / "dumps").rglob("*.bin")), "a refused upload stores nothing"


def test_a_viewer_reads_and_exports_but_changes_nothing(site):
    rec, dump = site["rec1"], site["dump1"]
    with _as(site, "viewer") as c:
        assert [b["serial"] for b in c.get("/api/boards").json()] == [1001]
        assert c.get(f"/api/recordings/{rec['id']}/export.csv").status_code == 200
        assert c.get(f"/api/dumps/{dump['id']}/raw").status_code == 200
        assert upload(c, make_dump(serial=1001, seed=9)).status_code == 403
        assert c.patch("/api/boards/1001", json={"name": "mine"}).status_code == 403
        assert c.post(f"/api/dumps/{dump['id']}/reprocess").status_code == 403
        assert c.delete(f"/api/dumps/{dump['id']}").status_code == 403
        assert c.get("/api/audit").status_code == 403
        assert c.post("/api/tokens", json={"fleet_id": 1, "name": "x", "role": "viewer"}).status_code == 403
        me = c.get("/api/session").json()
        assert (
            me["kind"] == "user"
            and me["name"] == "vera"
            and [{k: f[k] for k in ("id", "name", "role")} for f in me["fleets"]]
            == [{"id": 1, "name": "default", "role": "viewer"}]
        )
        # the server says what the role allows there, so a page need not know the role table
        assert me["fleets"][0]["actions"] == sorted(actions_of("viewer"))
        assert "dump.read" in me["fleets"][0]["actions"] and "dump.upload" not in me["fleets"][0]["actions"]


def test_each_board_dump_recording_and_trip_says_its_fleet(site):
    """The pages decide by the caller's role in the fleet of what they show (issue 10.1): every
    resource a page shows names its fleet, and /api/session says what each role allows there."""
    _user(site["server"].application, "olga", 1, "viewer")  # admin of fleet 2, viewer of fleet 1
    with _as(site, "outsider") as c:
        me = c.get("/api/session").json()
        allowed = {f["id"]: set(f["actions"]) for f in me["fleets"]}
        fleet2 = site["dump2"]["fleet_id"]
        assert fleet2 != 1 and "board.edit" in allowed[fleet2] and "board.edit" not in allowed[1]
        for dump, fleet in ((site["dump1"], 1), (site["dump2"], fleet2)):
            row = c.get(f"/api/dumps/{dump['id']}").json()
            assert row["fleet_id"] == fleet
            assert c.get(f"/api/boards/{row['board_serial']}").json()["fleet_id"] == fleet
            for rec_id in row["recording_ids"]:
                assert c.get(f"/api/recordings/{rec_id}").json()["fleet_id"] == fleet
            assert c.get(f"/api/dumps/{dump['id']}/trip").json()["fleet_id"] == fleet
        assert {b["serial"]: b["fleet_id"] for b in c.get("/api/boards").json()} == {1001: 1, 2002: fleet2}


def test_an_operator_uploads_and_reprocesses_but_does_not_administer(site):
    dump = site["dump1"]
    with _as(site, "operator") as c:
        r = upload(c, make_dump(serial=1003, segments=(200,), seed=3))
        assert r.status_code == 201, r.text
        assert c.get("/api/boards/1003").status_code == 200, "a new board joins the uploader's fleet"
        assert c.post(f"/api/dumps/{dump['id']}/reprocess").status_code == 202
        assert c.patch("/api/boards/1001", json={"name": "mine"}).status_code == 403
        assert c.delete(f"/api/dumps/{dump['id']}").status_code == 403
        assert c.get("/api/fleets/1/members").status_code == 403
        share = c.post("/api/shares", json={"kind": "recording", "target_id": site["rec1"]["id"]})
        assert share.status_code == 201


def test_a_member_of_another_fleet_sees_none_of_it_and_its_ids_answer_404(site):
    rec, dump = site["rec1"], site["dump1"]
    with _as(site, "outsider") as c:
        assert [b["serial"] for b in c.get("/api/boards").json()] == [2002]
        assert [d["id"] for d in c.get("/api/dumps").json()] == [site["dump2"]["id"]]
        assert all(r["board_serial"] == 2002 for r in c.get("/api/recordings").json())
        assert all(j["dump_id"] == site["dump2"]["id"] for j in c.get("/api/jobs").json())
        for method, path in (
            ("GET", f"/api/recordings/{rec['id']}"),
            ("GET", f"/api/recordings/{rec['id']}/export.csv"),
            ("GET", f"/api/dumps/{dump['id']}"),
            ("GET", f"/api/dumps/{dump['id']}/raw"),
            ("DELETE", f"/api/dumps/{dump['id']}"),
            ("GET", "/api/boards/1001"),
            ("PATCH", "/api/boards/1001"),
            ("GET", f"/api/jobs/{site['job1']['id']}"),
            ("GET", f"/api/jobs/{site['job1']['id']}/events"),
            ("GET", "/api/fleets/1/members"),
        ):
            kwargs = {"json": {"name": "stolen"}} if method == "PATCH" else {}
            r = c.request(method, path, **kwargs)
            assert r.status_code == 404, (method, path, r.status_code, r.text)
        assert c.post("/api/viewer/sessions", json={"recording_id": rec["id"]}).status_code == 404
        assert c.post("/api/shares", json={"kind": "dump", "target_id": dump["id"]}).status_code == 404
    with site["server"].client() as admin:
        assert admin.get("/api/boards/1001").json()["name"] != "stolen"


def test_an_admin_deletes_a_dump_with_its_results_and_the_audit_log_says_who(site, settings):
    dump = site["dump1"]
    with site["server"].client() as c:
        assert c.patch("/api/boards/1001", json={"name": "left wing"}).status_code == 200
        assert c.delete(f"/api/dumps/{dump['id']}").status_code == 204
        assert c.get(f"/api/dumps/{dump['id']}").status_code == 404
        assert c.get(f"/api/recordings/{site['rec1']['id']}").status_code == 404
        assert not list((settings.data_dir / "dumps").rglob(f"{dump['sha256']}.bin"))
        assert c.put("/api/fleets/1/members/vera", json={"role": "operator"}).status_code == 200
        log = c.get("/api/audit").json()
        actions = [(e["actor"], e["action"], e["target"]) for e in log]
        assert ("user:admin", "dump.delete", f"dump {dump['id']}") in actions
        assert ("user:admin", "dump.upload", f"dump {dump['id']}") in actions
        assert ("user:admin", "member.set", "user vera") in actions
        assert all(e["fleet_id"] in (1, None) for e in log), "an admin reads their own fleets' log"
        assert not any(e["target"] == f"dump {site['dump2']['id']}" for e in log)
        assert c.delete("/api/fleets/1/members/admin").status_code == 409, "a fleet keeps one admin"


def test_api_tokens_are_shown_once_stored_hashed_scoped_and_revocable(site, settings):
    with site["server"].client() as c:
        r = c.post("/api/tokens", json={"fleet_id": 1, "name": "station 7", "role": "operator"})
        assert r.status_code == 201
        token, token_id = r.json()["token"], r.json()["id"]
        assert token.startswith("mrec_")
        listed = c.get("/api/tokens").json()
        assert [t["id"] for t in listed] == [token_id] and "token" not in listed[0]
        assert listed[0]["last_used_at"] is None
    bearer = {"Authorization": f"Bearer {token}"}
    with httpx.Client(base_url=site["server"].url, timeout=60, headers=bearer) as t:
        assert upload(t, make_dump(serial=1004, segments=(200,), seed=4)).status_code == 201
        assert t.get("/api/boards/2002").status_code == 404, "scoped to its fleet"
        assert t.patch("/api/boards/1001", json={"name": "x"}).status_code == 403, "and to its role"
    with site["server"].client() as c:
        assert c.get("/api/tokens").json()[0]["last_used_at"] is not None
        assert c.delete(f"/api/tokens/{token_id}").json()["revoked_at"] is not None
    with httpx.Client(base_url=site["server"].url, timeout=60, headers=bearer) as t:
        r = t.get("/api/boards")
        assert r.status_code == 401 and r.json()["error"]["code"] == "bad_token"
    db = sqlite3.connect(settings.db_path)
    assert token.encode() not in settings.db_path.read_bytes()
    assert db.execute("SELECT length(secret_sha256) FROM api_tokens").fetchone() == (64,)


def test_a_share_link_opens_one_recording_read_only_until_it_expires_or_is_revoked(site, settings):
    rec = site["rec1"]
    with site["server"].client() as c:
        made = c.post("/api/shares", json={"kind": "recording", "target_id": rec["id"], "expires_in_s": 3600}).json()
    url, share_id = made["url"], made["id"]
    with httpx.Client(timeout=60) as anon:
        r = anon.get(url)
        assert r.status_code == 303 and r.headers["location"] == f"/#/recordings/{rec['id']}"
        cookie = r.headers["set-cookie"].lower()
        assert "httponly" in cookie and "samesite=lax" in cookie
        base = site["server"].url
        assert anon.get(f"{base}/api/recordings/{rec['id']}").status_code == 200
        assert anon.get(f"{base}/api/recordings/{rec['id']}/series", params={"points": 100}).status_code == 200
        assert anon.get(f"{base}/api/session").json()["kind"] == "share"
        listed = anon.get(f"{base}/api/recordings").json()
        assert [r["id"] for r in listed] == [rec["id"]], "it lists nothing else"
        assert anon.get(f"{base}/api/dumps").json() == [] and anon.get(f"{base}/api/boards").status_code == 403
        assert anon.get(f"{base}/api/dumps/{site['dump2']['id']}").status_code == 404
        assert anon.patch(f"{base}/api/boards/1001", json={"name": "x"}).status_code == 404
        with httpx.Client(base_url=base, cookies=anon.cookies, timeout=60) as reader:
            assert upload(reader, make_dump(serial=9)).status_code == 403
        with site["server"].client() as c:
            assert c.delete(f"/api/shares/{share_id}").json()["revoked_at"] is not None
        assert anon.get(f"{base}/api/recordings/{rec['id']}").status_code == 401
        assert anon.get(url).status_code == 404
    with site["server"].client() as c:
        expiring = c.post("/api/shares", json={"kind": "dump", "target_id": site["dump1"]["id"], "expires_in_s": 60})
    db = sqlite3.connect(settings.db_path)
    with db:
        db.execute("UPDATE share_links SET expires_at_s = 0 WHERE id = ?", [expiring.json()["id"]])  # an hour later
    with httpx.Client(timeout=60) as anon:
        assert anon.get(expiring.json()["url"]).status_code == 404


def test_passwords_are_stored_as_argon2_hashes_and_sign_in_sets_a_safe_cookie(site, settings):
    with site["server"].client() as c:
        accounts.set_password(site["server"].application, Actor.cli(), "vera", PASSWORD)
        row = (
            sqlite3.connect(settings.db_path).execute("SELECT password_hash FROM users WHERE name = 'vera'").fetchone()
        )
        assert row[0].startswith("$argon2id$")
        assert PASSWORD.encode() not in settings.db_path.read_bytes()
        wal = settings.db_path.with_name("mrec.db-wal")
        assert not wal.exists() or PASSWORD.encode() not in wal.read_bytes()
    with httpx.Client(base_url=site["server"].url, timeout=60) as c:
        r = c.post("/api/session", json={"name": "vera", "password": PASSWORD})
        assert r.status_code == 200 and r.json()["name"] == "vera"
        cookie = r.headers["set-cookie"].lower()
        assert "httponly" in cookie and "samesite=lax" in cookie and "secure" not in cookie  # plain HTTP here
        assert c.get("/api/boards").status_code == 200
        assert c.delete("/api/session").status_code == 204
        c.cookies.clear()
        assert c.get("/api/boards").status_code == 401
    with httpx.Client(base_url=site["server"].url, timeout=60, cookies=site["people"]["viewer"]) as stale:
        assert stale.get("/api/boards").status_code == 401, "a new password ends the old sessions"


def test_failed_sign_ins_are_limited_per_account_and_per_address(site):
    accounts.set_password(site["server"].application, Actor.cli(), "otto", PASSWORD)
    with httpx.Client(base_url=site["server"].url, timeout=60) as c:
        for _ in range(accounts.ACCOUNT_FAILURES):
            assert c.post("/api/session", json={"name": "otto", "password": "guess guess"}).status_code == 401
        r = c.post("/api/session", json={"name": "otto", "password": PASSWORD})
        assert r.status_code == 429 and r.json()["error"]["retry_after_s"] > 0, "locked, even with the password"
        for i in range(accounts.ADDRESS_FAILURES - accounts.ACCOUNT_FAILURES):
            assert c.post("/api/session", json={"name": f"nobody{i}", "password": "guess guess"}).status_code == 401
        r = c.post("/api/session", json={"name": "vera", "password": "whatever"})
        assert r.status_code == 429, "this address tried too many"


def test_the_cli_manages_users_and_tokens_and_ingests_to_a_remote_server(site, settings, tmp_path):
    runner = CliRunner()
    d = ["--data-dir", str(settings.data_dir)]

    def mrec(*args, stdin=None):
        return runner.invoke(cli_app, [*args, *d], input=stdin)

    r = mrec("users", "add", "carla", "--role", "operator", "--password-stdin", stdin=PASSWORD + "\n")
    assert r.exit_code == 0, r.output
    assert mrec("users", "add", "carla", "--no-password").exit_code == 3, "the name is taken"
    assert mrec("users", "add", "shorty", "--password-stdin", stdin="short\n").exit_code == 3
    assert "carla\tdefault:operator" in mrec("users", "list").output
    assert mrec("users", "grant", "carla", "--role", "viewer", "--fleet", "nope").exit_code == 4
    assert mrec("users", "passwd", "nobody", "--password-stdin", stdin=PASSWORD + "\n").exit_code == 4
    made = mrec("tokens", "create", "station", "--role", "operator")
    assert made.exit_code == 0, made.output
    token = made.stdout.strip().splitlines()[0]
    assert token.startswith("mrec_")
    dump = tmp_path / "remote.bin"
    dump.write_bytes(make_dump(serial=1005, segments=(200,), seed=6))
    url = site["server"].url
    r = runner.invoke(cli_app, ["ingest", "--server", url, "--token", token, "--no-wait", str(dump)])
    assert r.exit_code == 0, r.output
    assert "queued as job" in r.output
    with site["server"].client() as c:
        assert c.get("/api/boards/1005").status_code == 200
    (token_id,) = [line.split("\t")[0] for line in mrec("tokens", "list").output.splitlines() if "station" in line]
    assert mrec("tokens", "revoke", token_id).exit_code == 0
    r = runner.invoke(cli_app, ["ingest", "--server", url, "--token", token, str(dump)])
    assert r.exit_code == EXIT_DENIED and "revoked" in r.output
    link = mrec("users", "link", "carla", "--url", url)
    assert link.exit_code == 0
    with httpx.Client(timeout=60) as c:
        assert c.get(link.stdout.strip()).status_code == 303
        assert c.get(f"{url}/api/session").json()["name"] == "carla"
    assert mrec("users", "remove", "carla").exit_code == 0


def test_the_secure_cookies_setting_marks_the_session_cookie_secure(settings):
    """Behind a TLS proxy mrec sees plain HTTP: the setting (MREC_SECURE_COOKIES) says so."""
    from dataclasses import replace

    with ServerThread(replace(settings, secure_cookies=True)) as srv:
        accounts.set_password(srv.application, Actor.cli(), "admin", PASSWORD)
        with httpx.Client(base_url=srv.url, timeout=60) as c:
            r = c.post("/api/session", json={"name": "admin", "password": PASSWORD})
        assert r.status_code == 200
        assert "secure" in r.headers["set-cookie"].lower().split("; ")
