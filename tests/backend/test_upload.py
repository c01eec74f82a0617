"""POST /api/dumps against a real server and a real SQLite file: new, duplicate, bad."""

from __future__ import annotations

import hashlib
import os

from backend_testkit import make_dump, upload

from backend.store import connect


def test_new_dump_is_stored_exactly_and_queued(client, settings):
    data = make_dump(serial=2001)
    r = upload(client, data, "box-17.bin")
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["duplicate"] is False
    dump, job = body["dump"], body["job"]
    assert dump["sha256"] == hashlib.sha256(data).hexdigest()
    assert dump["size_bytes"] == len(data)
    assert dump["board_serial"] == 2001
    assert dump["filename"] == "box-17.bin"
    assert dump["parse_report"]["n_segments"] == 2
    assert dump["parse_report"]["n_records"] == 500
    assert body["salvage"]["complete"] is True
    assert job["state"] == "queued" and job["dump_id"] == dump["id"]
    stored = settings.data_dir / "dumps" / dump["sha256"][:2] / f"{dump['sha256']}.bin"
    assert stored.read_bytes() == data
    assert not os.access(stored, os.W_OK) or os.geteuid() == 0  # read-only (root may write anyway)
    assert client.get(f"/api/dumps/{dump['id']}/raw").content == data
    assert client.get("/api/boards").json()[0]["serial"] == 2001
    assert list((settings.data_dir / "tmp").iterdir()) == []


def test_same_bytes_again_is_the_same_dump(client, settings):
    data = make_dump(serial=2002)
    first = upload(client, data, "a.bin").json()
    again = upload(client, data, "copy-of-a.bin")
    assert again.status_code == 200
    body = again.json()
    assert body["duplicate"] is True
    assert body["dump"]["id"] == first["dump"]["id"]
    assert body["dump"]["filename"] == "a.bin"  # the earlier upload is not changed
    assert body["job"]["id"] == first["job"]["id"]
    db = connect(settings.db_path)
    assert db.execute("SELECT COUNT(*) FROM dumps").fetchone()[0] == 1
    assert db.execute("SELECT COUNT(*) FROM jobs").fetchone()[0] == 1
    assert len(list((settings.data_dir / "dumps").rglob("*.bin"))) == 1


def test_empty_file_is_400(client):
    r = upload(client, b"")
    assert r.status_code == 400
    assert r.json()["error"]["code"] == "empty"


def test_text_file_is_422_and_kept_for_forensics(client, settings):
    data = b"lat,lon\n30.5,114.3\n" * 50
    r = upload(client, data, "track.csv")
    assert r.status_code == 422
    err = r.json()["error"]
    assert err["code"] == "not_a_dump"
    assert "text" in err["message"]
    sha = hashlib.sha256(data).hexdigest()
    assert (settings.data_dir / "rejected" / sha[:2] / f"{sha}.bin").read_bytes() == data
    again = upload(client, data, "track.csv")
    assert again.status_code == 422
    rejected = client.get("/api/dumps/rejected").json()
    assert len(rejected) == 1 and rejected[0]["times_received"] == 2
    assert client.get("/api/dumps").json() == []


def test_random_bytes_are_422(client):
    r = upload(client, os.urandom(200_000), "noise.bin")
    assert r.status_code == 422
    assert r.json()["error"]["code"] in {"not_a_dump", "wrong_size"}


def test_over_the_size_limit_is_413_and_nothing_is_kept(server, settings):

    limit = settings.max_upload_bytes
    with server.client() as c:
        r = upload(c, b"\0" * (limit + 100_000))  # Content-Length alone tells (a file past the chip is 422 earlier)
    assert r.status_code == 413
    assert r.json()["error"]["code"] == "too_large"
    assert list((settings.data_dir / "tmp").iterdir()) == []
    assert list((settings.data_dir / "dumps").rglob("*.bin")) == []


def test_not_multipart_and_no_file(client):
    r = client.post("/api/dumps", content=b"\x00" * 10, headers={"content-type": "application/octet-stream"})
    assert r.status_code == 415
    assert r.json()["error"]["code"] == "not_multipart"
    r = client.post("/api/dumps", data={"note": "no file here"}, files={})
    assert r.status_code in (400, 415)
    r = client.post("/api/dumps", files={"note": (None, "just a field")})
    assert r.status_code == 400
    assert r.json()["error"]["code"] == "no_file"


def test_damaged_dump_is_salvaged_and_says_what_was_lost(client):
    data = bytearray(make_dump(serial=2003, segments=(600,)))
    page = 528 if len(data) == 8192 * 528 else 512
    for p in (1, 2):  # clobber two pages in the middle of the segment
        data[p * page + 40 : p * page + 60] = b"\x55" * 20
    r = upload(client, bytes(data), "damaged.bin")
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["salvage"]["complete"] is False
    assert body["salvage"]["lost"], body["salvage"]
    assert body["dump"]["parse_report"]["pages_corrupt"] >= 1


def test_bad_uploads_never_change_an_earlier_dump(client, settings):
    good = make_dump(serial=2004)
    first = upload(client, good).json()["dump"]
    for bad in (b"", b"hello", os.urandom(5000)):
        assert upload(client, bad).status_code in (400, 422)
    dumps = client.get("/api/dumps").json()
    assert [d["id"] for d in dumps] == [first["id"]]
    assert dumps[0]["sha256"] == first["sha256"]
    assert client.get(f"/api/dumps/{first['id']}/raw").content == good


def test_malformed_and_truncated_multipart_are_400(client, settings):
    boundary = "xyzzy"
    head = (
        f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="d.bin"\r\n'
        "Content-Type: application/octet-stream\r\n\r\n"
    ).encode()
    ctype = {"content-type": f"multipart/form-data; boundary={boundary}"}
    truncated = client.post("/api/dumps", content=head + make_dump(serial=2005)[:100_000], headers=ctype)
    assert truncated.status_code == 400 and truncated.json()["error"]["code"] in {"truncated_upload", "bad_multipart"}
    garbage = client.post("/api/dumps", content=b"\r\n\r\nnot multipart at all" * 10, headers=ctype)
    assert garbage.status_code == 400
    assert client.get("/api/dumps").json() == []
    assert list((settings.data_dir / "tmp").iterdir()) == []


def test_filename_is_reduced_to_its_last_part(client):
    r = upload(client, make_dump(serial=2006), "../../etc/cron.d/evil.bin")
    assert r.status_code == 201
    assert r.json()["dump"]["filename"] == "evil.bin"


def test_concurrent_uploads_of_the_same_bytes_make_one_dump(client, settings):
    from concurrent.futures import ThreadPoolExecutor

    import httpx

    data = make_dump(serial=2007)

    def send(_):
        with httpx.Client(base_url=str(client.base_url), timeout=60, cookies=client.cookies) as c:
            return upload(c, data)

    with ThreadPoolExecutor(4) as pool:
        answers = list(pool.map(send, range(4)))
    assert sorted(a.status_code for a in answers) == [200, 200, 200, 201]
    assert len({a.json()["dump"]["id"] for a in answers}) == 1
    db = connect(settings.db_path)
    assert db.execute("SELECT COUNT(*) FROM dumps").fetchone()[0] == 1
    assert db.execute("SELECT COUNT(*) FROM jobs").fetchone()[0] == 1
