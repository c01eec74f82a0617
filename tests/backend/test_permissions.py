"""The one permission check is asked by every use case: with a deny-all policy injected into
the application, every /api endpoint answers 403 (before doing anything), every WebSocket
closes with 4403, and the CLI's commands refuse with exit 7; with the default policy, the
same requests are served."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import websockets.sync.client
from backend_testkit import all_routes, make_dump, route_request, route_url
from fastapi.routing import APIRoute, APIWebSocketRoute
from server_testkit import ServerThread
from typer.testing import CliRunner

from backend.cli import EXIT_DENIED
from backend.cli import app as cli_app
from backend.permissions import ACTIONS, Actor, Permissions, Resource, deny_all

REPO = Path(__file__).resolve().parents[2]
USECASES = REPO / "backend" / "usecases"


@pytest.fixture
def denied(settings):
    with ServerThread(settings, policy=deny_all) as srv:
        yield srv


def test_every_api_endpoint_refuses_with_a_deny_all_policy(denied, settings):
    routes = [
        (m, r.path)
        for r in all_routes(denied.app)
        if isinstance(r, APIRoute) and r.path.startswith("/api/") and r.include_in_schema
        for m in sorted(r.methods - {"HEAD"})
    ]
    documented = {
        (m.upper(), p) for p, ops in denied.app.openapi()["paths"].items() for m in ops if p.startswith("/api/")
    }
    assert set(routes) == documented, "every endpoint is tested, and every one is in the OpenAPI document"
    assert len(routes) >= 30, routes
    with denied.client() as c:  # signed in: the policy, not the missing session, refuses
        for method, path in routes:
            r = route_request(c, method, path)
            assert r.status_code == 403, (method, path, r.status_code, r.text)
            error = r.json()["error"]
            assert error["code"] == "forbidden" and error["action"] in ACTIONS, (method, path, error)
    assert not list((settings.data_dir / "dumps").rglob("*.bin")), "a refused upload stores nothing"
    assert not list(settings.tmp_dir.iterdir()), "and leaves nothing in tmp/"


def test_every_websocket_closes_with_4403_when_refused(denied):
    sockets = [r.path for r in all_routes(denied.app) if isinstance(r, APIWebSocketRoute)]
    assert sorted(sockets) == ["/api/live/ws", "/api/viewer/sessions/{token}/cursor", "/viewer/ws/{token}"]
    for path in sockets:
        with websockets.sync.client.connect(
            denied.ws_url + route_url(path), open_timeout=60, additional_headers=denied.ws_headers
        ) as ws:
            with pytest.raises(websockets.exceptions.ConnectionClosed) as closed:
                ws.recv(timeout=60)
        assert closed.value.rcvd.code == 4403, path


def test_the_same_requests_are_served_with_the_default_policy(client):
    assert client.get("/api/health").status_code == 200
    assert client.get("/api/boards").json() == []
    assert client.get("/api/boards/1001").status_code == 404  # asked, allowed, then not found


def test_the_cli_refuses_with_exit_7(tmp_path, data_dir):
    dump = tmp_path / "d.bin"
    dump.write_bytes(make_dump(serial=1002))
    runner = CliRunner()
    for args in (
        ["ingest", str(dump), "--data-dir", str(data_dir)],
        ["export", "1", "--data-dir", str(data_dir)],
        ["worker", "--once", "--data-dir", str(data_dir)],
        ["events", "--dump-id", "1", "--data-dir", str(data_dir)],
    ):
        r = runner.invoke(cli_app, args, obj={"policy": deny_all})
        assert r.exit_code == EXIT_DENIED, (args, r.output)
        assert "may not" in r.output
    r = runner.invoke(cli_app, ["ingest", str(dump), "--data-dir", str(data_dir), "--no-wait"])
    assert r.exit_code == 0, r.output  # the default policy allows it


def test_an_unknown_action_is_a_programming_error():
    with pytest.raises(ValueError, match="unknown action"):
        Permissions().allowed(Actor.anonymous(), "dump.obliterate", Resource("dump", 1))


def _use_cases() -> dict[str, tuple[Path, ast.FunctionDef]]:
    """Every use case: a public function of backend/usecases/ whose first parameters are (app, actor)."""
    found = {}
    for path in sorted(USECASES.glob("*.py")):
        for fn in ast.parse(path.read_text()).body:
            if (
                isinstance(fn, ast.FunctionDef)
                and not fn.name.startswith("_")
                and [a.arg for a in fn.args.args[:2]] == ["app", "actor"]
            ):
                found[fn.name] = (path, fn)
    return found


def test_every_use_case_asks_the_permission_check_before_anything_else():
    """In each use case, the first use of `app` is `app.permissions.require(actor, ...)`, or
    handing `app` to another use case (which asks first)."""
    cases = _use_cases()
    assert len(cases) >= 40, sorted(cases)
    for name, (path, fn) in cases.items():
        parents = {child: node for node in ast.walk(fn) for child in ast.iter_child_nodes(node)}
        uses = sorted(
            (n for n in ast.walk(fn) if isinstance(n, ast.Name) and n.id == "app"),
            key=lambda n: (n.lineno, n.col_offset),
        )
        assert uses, f"{path.name}:{name} never uses the application"
        first, parent = uses[0], parents[uses[0]]
        asks = (
            isinstance(parent, ast.Attribute)
            and parent.attr == "permissions"
            and isinstance(parents[parent], ast.Attribute)
            and parents[parent].attr == "require"
        )
        delegates = (
            isinstance(parent, ast.Call)
            and isinstance(parent.func, ast.Name)
            and parent.func.id in cases
            and first in parent.args
        )
        assert asks or delegates, f"{path.name}:{name}: the first use of app (line {first.lineno}) is not the check"
