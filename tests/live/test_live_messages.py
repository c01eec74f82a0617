"""What the live socket sends is what /openapi.json says: every message of a real streaming
session on the pty board validates against the schema FastAPI publishes (components.schemas,
backend/api/schemas.py; the job events' test is tests/backend/test_event_schemas.py)."""

from __future__ import annotations

import jsonschema
import pytest


def _validator(openapi: dict, name: str) -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(
        {"$ref": f"#/components/schemas/{name}", "components": openapi["components"]}
    )


@pytest.fixture
def openapi(client) -> dict:
    return client.get("/openapi.json").json()


def test_the_message_schemas_are_published(openapi):
    schemas = openapi["components"]["schemas"]
    for name in (
        "LiveMessage",
        "SessionsMessage",
        "StatusMessage",
        "SamplesMessage",
        "FlashMessage",
        "ClosedMessage",
        "LiveStatus",
        "LiveRow",
        "FlashStatus",
        "Job",
        "JobsEnd",
        "Cursor",
    ):
        assert name in schemas, name
    assert {b["$ref"].rsplit("/", 1)[1] for b in schemas["LiveMessage"]["oneOf"]} == {
        "SessionsMessage",
        "StatusMessage",
        "SamplesMessage",
        "FlashMessage",
        "ClosedMessage",
    }
    assert schemas["LiveRow"]["additionalProperties"] is False
    assert schemas["LiveStatus"]["additionalProperties"] is False


def test_every_live_message_of_a_session_matches_the_schema(client, board, ws, openapi):
    live = _validator(openapi, "LiveMessage")
    status = _validator(openapi, "LiveStatus")
    s = client.post("/api/live/sessions", json={"port": board.port_path}).json()
    status.validate(s)
    client.post(f"/api/live/sessions/{s['id']}/stream", json={"rate_hz": 50}).raise_for_status()
    ws.wait_for(lambda m: sum(1 for r in ws.rows(s["id"]) if r.get("fix")) >= 2, "rows with two GPS fixes")
    status.validate(client.get(f"/api/live/sessions/{s['id']}").json())
    assert client.delete(f"/api/live/sessions/{s['id']}").status_code == 204
    ws.wait_for(lambda m: any(x.get("type") == "closed" for x in m), "the closed message")
    kinds = set()
    for message in list(ws.messages):
        live.validate(message)
        kinds.add(message["type"])
    assert {"sessions", "status", "samples", "closed"} <= kinds
    rows = ws.rows(s["id"])
    assert any("fix" in r for r in rows) and all(r.get("fix", True) is True for r in rows), (
        "`fix` is present (true) on fix rows only"
    )
    assert all("rx_ms" in r and "tick" in r for r in rows)


def _batch_columns(n: int, rng) -> tuple[dict, list[tuple]]:
    """A fused batch as the worker has it, with every case of the wire rows: NaN and infinities
    (null on the wire), fixes, a gap, rows with and without rx_ms, large and tiny magnitudes."""
    import numpy as np

    from backend.live.stream import WIRE_FIELDS

    cols = {k: rng.normal(0.0, 10.0 ** rng.integers(-6, 13), n) for k in WIRE_FIELDS}
    cols["utc_ms"] = 1.781575290e12 + np.arange(n) * 10.0 + 0.25
    cols["roll_deg"][::7] = np.nan
    cols["airspeed_mps"][1::5] = np.inf
    cols["alt_m"][2::9] = -np.inf
    cols["lat_deg"][:] = np.nan  # a whole column unknown
    cols["at_fix"] = np.arange(n) % 4 == 0
    pending = [
        (65530 + k, float(cols["t_s"][k]), None, None, None if k % 3 == 0 else 1.7e12 + k * 10.03, k == 2)
        for k in range(n)
    ]
    return cols, pending


@pytest.mark.parametrize("n", [1, 2, 13, 200])
def test_a_samples_batch_decodes_to_what_the_model_gives(n, openapi):
    """The worker writes its samples message from the batch's columns with one json.dumps, no
    LiveRow model per row: the bytes must decode to exactly what SamplesMessage serialises for
    the same rows, and validate against the published schema."""
    import json

    import numpy as np

    from backend.live.messages import SamplesBatch, SamplesMessage
    from backend.live.stream import LiveStream

    cols, pending = _batch_columns(n, np.random.default_rng(n))
    rows = LiveStream._wire_rows(cols, pending)
    fast = SamplesBatch("s1", rows).to_json()
    model = SamplesMessage(session="s1", rows=rows).to_json()
    assert json.loads(fast) == json.loads(model)
    _validator(openapi, "LiveMessage").validate(json.loads(fast))
    replay = SamplesBatch("s1", rows, replay=True).to_json()
    assert json.loads(replay) == json.loads(SamplesMessage(session="s1", rows=rows, replay=True).to_json())


def test_a_nan_that_reaches_a_samples_batch_is_null_as_the_model_writes_it():
    """Never the invalid JSON token NaN: a browser's JSON.parse would refuse the whole message."""
    import json

    from backend.live.messages import SamplesBatch, SamplesMessage
    from backend.live.stream import WIRE_FIELDS

    rows = [{"tick": 1, **dict.fromkeys(WIRE_FIELDS, 1.5), "t_s": float("nan"), "alt_m": float("inf")}]
    text = SamplesBatch("s1", rows).to_json()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == json.loads(SamplesMessage(session="s1", rows=rows).to_json())


def test_a_socket_that_joins_mid_stream_gets_the_last_minute_as_one_replay(client, board, ws, server, openapi):
    """The replay is the rows the first socket already had, in tick order, as one samples message
    with `replay` true that validates against the schema; then the stream goes on without it."""
    from live_testkit import WsCollector

    live = _validator(openapi, "LiveMessage")
    s = client.post("/api/live/sessions", json={"port": board.port_path}).json()
    client.post(f"/api/live/sessions/{s['id']}/stream", json={"rate_hz": 50}).raise_for_status()
    ws.wait_for(lambda m: len(ws.rows(s["id"])) >= 40, "40 rows on the first socket")
    late = WsCollector(server.ws_url + "/api/live/ws", server.ws_headers)
    try:
        replays = late.wait_for(
            lambda m: [x for x in m if x.get("type") == "samples" and x.get("replay")], "the replay message"
        )
        assert len(replays) == 1
        replay = replays[0]
        live.validate(replay)
        ticks = [r["tick"] for r in replay["rows"]]
        assert len(ticks) >= 40 and ticks == sorted(ticks)
        seen = {r["tick"]: r for r in ws.rows(s["id"])}
        assert all(seen[r["tick"]] == r for r in replay["rows"] if r["tick"] in seen), "the rows the stream sent"
        late.wait_for(
            lambda m: any(x.get("type") == "samples" and not x.get("replay") for x in m), "live rows after the replay"
        )
    finally:
        late.close()
    assert client.delete(f"/api/live/sessions/{s['id']}").status_code == 204
