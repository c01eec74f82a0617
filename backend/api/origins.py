"""Who may send a request: the Host it names (DNS rebinding) and the page it comes from (CSRF,
cross-site WebSocket hijacking). One ASGI middleware in front of every route, WebSockets too.

- Host: every HTTP request and WebSocket must name one of `settings.trusted_hosts` (loopback,
  the bound host, `--allowed-host`); a rebinding page's requests name the attacker's domain and
  are refused with 400 `host_not_allowed`.
- Origin: a state-changing request (POST, PUT, PATCH, DELETE) and every WebSocket handshake that
  comes from a browser page must come from this origin or a configured one (`--allowed-origin`).
  The page is the `Origin` header; without it the `Referer`'s origin; without both,
  `Sec-Fetch-Site: cross-site` or `same-site` is still a foreign page. A request with none of
  them is not from a browser page (curl, the CLI, a script) and passes. Refused: 403
  `cross_origin`, or a WebSocket handshake answered 403 before it is accepted.

Pure ASGI (not BaseHTTPMiddleware), so uploads and event streams keep streaming.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from urllib.parse import urlsplit

from starlette.types import ASGIApp, Message, Receive, Scope, Send

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS", "TRACE"})
DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}
FOREIGN_FETCH_SITES = ("cross-site", "same-site")  # same-site: another port or subdomain, still not us


def split_host(value: str) -> tuple[str, int | None]:
    """("host", port or None) of a Host header or URL netloc; IPv6 without its brackets."""
    value = value.strip().lower()
    if value.startswith("["):
        host, _, rest = value[1:].partition("]")
        port = rest[1:] if rest.startswith(":") else ""
    elif value.count(":") == 1:
        host, _, port = value.partition(":")
    else:
        host, port = value, ""
    return host.rstrip("."), int(port) if port.isdigit() else None


def normalize_origin(origin: str) -> str | None:
    """ "scheme://host:port" with the port always written, or None for "null" and non-URLs."""
    parts = urlsplit(origin.strip().lower())
    if parts.scheme not in DEFAULT_PORTS or not parts.netloc:
        return None
    host, port = split_host(parts.netloc.rpartition("@")[2])
    if not host:
        return None
    shown = f"[{host}]" if ":" in host else host
    return f"{parts.scheme}://{shown}:{port or DEFAULT_PORTS[parts.scheme]}"


class RequestGuard:
    """Refuses foreign Host headers and foreign pages (see the module's docstring)."""

    def __init__(self, app: ASGIApp, *, trusted_hosts: Iterable[str], allowed_origins: Iterable[str] = ()):
        self.app = app
        self.trusted_hosts = frozenset(h.lower() for h in trusted_hosts)
        self.allowed_origins = frozenset(o for o in (normalize_origin(x) for x in allowed_origins) if o)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        host_header = headers.get("host", "")
        host, _ = split_host(host_header)
        if host not in self.trusted_hosts:
            await _refuse(
                scope,
                receive,
                send,
                400,
                "host_not_allowed",
                f"this server does not answer for the host {host_header[:100]!r} (a DNS rebinding page?); "
                "an administrator can add it with `mrec serve --allowed-host NAME`",
            )
            return
        checked = scope["type"] == "websocket" or scope.get("method", "GET") not in SAFE_METHODS
        if checked:
            page = self.foreign_page(headers, host_header, scope)
            if page is not None:
                what = "open a WebSocket to" if scope["type"] == "websocket" else "change anything on"
                await _refuse(
                    scope,
                    receive,
                    send,
                    403,
                    "cross_origin",
                    f"a page from {page[:100]} may not {what} this server (a cross-site request); "
                    "use the dashboard itself, or a script without a browser",
                )
                return
        await self.app(scope, receive, send)

    def foreign_page(self, headers: dict[str, str], host_header: str, scope: Scope) -> str | None:
        """The foreign page a request comes from, or None when it is ours or not from a page."""
        origin = headers.get("origin")
        if origin is None and headers.get("referer"):
            parts = urlsplit(headers["referer"])
            origin = f"{parts.scheme}://{parts.netloc}" if parts.scheme and parts.netloc else "null"
        if origin is None:
            site = headers.get("sec-fetch-site", "")
            return f"another site (Sec-Fetch-Site: {site})" if site in FOREIGN_FETCH_SITES else None
        if self.same_origin(origin, host_header, scope) or normalize_origin(origin) in self.allowed_origins:
            return None
        return origin

    @staticmethod
    def same_origin(origin: str, host_header: str, scope: Scope) -> bool:
        """Does the page's origin name this server as the request reached it? Host and port are
        compared, not the scheme: one port serves one scheme, and behind a TLS proxy the page is
        https while the request reaching us is http. A Host without a port (a reverse proxy's)
        matches a page on its scheme's default port (https://name)."""
        normalized = normalize_origin(origin)
        if normalized is None:
            return False
        scheme, _, netloc = normalized.partition("://")
        page_host, page_port = split_host(netloc)
        host, port = split_host(host_header)
        if page_host != host:
            return False
        if port is None:
            return page_port == DEFAULT_PORTS[scheme]
        return page_port == port


async def _refuse(scope: Scope, receive: Receive, send: Send, status: int, code: str, message: str) -> None:
    """The error shape as an HTTP answer, or as the answer to a WebSocket handshake (before it is
    accepted: the browser sees the handshake fail, no message ever reaches the page)."""
    body = json.dumps({"error": {"code": code, "message": message}}).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    if scope["type"] == "http":
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})
        return
    connect: Message = await receive()
    if connect["type"] != "websocket.connect":
        return
    if "websocket.http.response" in scope.get("extensions", {}):
        await send({"type": "websocket.http.response.start", "status": status, "headers": headers})
        await send({"type": "websocket.http.response.body", "body": body})
    else:
        await send({"type": "websocket.close", "code": 1008, "reason": code})
