"""What accounts cost: an Argon2id hash and a sign-in (RFC 9106 parameters), and what a
signed-in request costs over the same request with the permission check alone, through a real
server on 127.0.0.1 (GET /api/boards with a session cookie, with an API token).

Run: .venv/bin/python benchmarks/accounts.py [--requests N]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import httpx

from backend.permissions import Actor, allow_all
from backend.settings import load_settings
from backend.usecases import accounts


def _median_ms(fn, n: int) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000)
    return statistics.median(times)


def main() -> None:
    from server_testkit import ServerThread

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--requests", type=int, default=300)
    args = parser.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    )
    from argon2 import PasswordHasher

    hasher = PasswordHasher()
    digest = hasher.hash("a password of some length")
    print(f"argon2id hash: {_median_ms(lambda: hasher.hash('a password of some length'), 10):.0f} ms median of 10")
    print(
        f"argon2id verify: {_median_ms(lambda: hasher.verify(digest, 'a password of some length'), 10):.0f} ms median of 10"
    )
    with tempfile.TemporaryDirectory() as tmp:
        settings = load_settings(Path(tmp) / "data")
        with ServerThread(settings) as srv:
            accounts.add_user(srv.application, Actor.cli(), "bench", "a password of some length")
            accounts.set_member(srv.application, Actor.cli(), 1, "bench", "viewer")
            with httpx.Client(base_url=srv.url, timeout=60) as c:
                ms = _median_ms(
                    lambda: c.post("/api/session", json={"name": "bench", "password": "a password of some length"}), 5
                )
                print(f"POST /api/session (sign-in): {ms:.0f} ms median of 5")
            token, _ = accounts.create_token(srv.application, Actor.cli(), 1, "bench", "viewer")
            cookie = srv.client()
            bearer = httpx.Client(base_url=srv.url, timeout=60, headers={"Authorization": f"Bearer {token}"})
            with cookie, bearer:
                for c in (cookie, bearer):
                    c.get("/api/boards")
                for _ in range(2):  # alternated, so that a load on the shared machine falls on both
                    for what, c in (("session cookie", cookie), ("API token", bearer)):
                        ms = _median_ms(lambda c=c: c.get("/api/boards"), args.requests)
                        print(f"GET /api/boards, {what}: {ms:.2f} ms median of {args.requests}")
        with ServerThread(settings, signed_in=False, policy=allow_all) as srv, srv.client() as c:
            c.get("/api/boards")
            print(
                f"GET /api/boards, no credentials, allow_all: {_median_ms(lambda: c.get('/api/boards'), args.requests):.2f} ms median of {args.requests}"
            )


if __name__ == "__main__":
    main()
