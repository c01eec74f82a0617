"""What the Host/Origin guard and the security headers cost per request (issue 10 section 2).

    .venv/bin/python benchmarks/request_guard.py [--requests N]

Calls an ASGI app that answers 204 at once, bare and behind RequestGuard + SecurityHeaders as
create_app stacks them, in this process (no sockets, so the figure is the middlewares' own
CPU), with the headers a browser sends on a same-origin POST. Prints CPU microseconds per
request for each and the difference, the median of 5 runs.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import time

from backend.api.headers import SecurityHeaders
from backend.api.origins import RequestGuard

HEADERS = [
    (b"host", b"127.0.0.1:8000"),
    (b"origin", b"http://127.0.0.1:8000"),
    (b"referer", b"http://127.0.0.1:8000/#/recordings/12"),
    (b"sec-fetch-site", b"same-origin"),
    (b"content-type", b"application/json"),
    (b"user-agent", b"Mozilla/5.0 (X11; Linux x86_64) Chrome/156"),
    (b"accept", b"*/*"),
    (b"accept-language", b"en"),
]


async def answer(scope, receive, send) -> None:
    await send({"type": "http.response.start", "status": 204, "headers": [(b"content-length", b"0")]})
    await send({"type": "http.response.body", "body": b""})


async def run(app, n: int) -> float:
    scope = {"type": "http", "method": "POST", "path": "/api/x", "headers": HEADERS, "scheme": "http"}

    async def receive():
        return {"type": "http.request", "body": b"", "more_body": False}

    async def send(message):
        pass

    start = time.process_time()
    for _ in range(n):
        await app(dict(scope), receive, send)
    return (time.process_time() - start) / n * 1e6


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--requests", type=int, default=50_000)
    n = parser.parse_args().requests
    guarded = SecurityHeaders(RequestGuard(answer, trusted_hosts=("127.0.0.1", "localhost", "::1")))
    bare_us, guarded_us = [], []
    for _ in range(5):
        bare_us.append(asyncio.run(run(answer, n)))
        guarded_us.append(asyncio.run(run(guarded, n)))
    bare, full = statistics.median(bare_us), statistics.median(guarded_us)
    print(f"requests per run: {n}, runs: 5 (median)")
    print(f"bare app:                    {bare:6.2f} us CPU per request")
    print(f"guard + security headers:    {full:6.2f} us CPU per request")
    print(f"cost of the two middlewares: {full - bare:6.2f} us CPU per request")


if __name__ == "__main__":
    main()
