"""The security headers of every answer: what a page of ours may load, who may frame it, and
that a browser must not guess content types or leak our addresses to other sites.

The dashboard loads only its own files (no inline script or style, no eval), so its policy is
`'self'` everywhere. A route with other needs sets its own Content-Security-Policy (the viser
page, backend/api/viewer.py) and this middleware leaves it as it is.
"""

from __future__ import annotations

from starlette.datastructures import MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

# 'self' covers ws:// and wss:// to this host and port (CSP 3), so the live socket connects.
# img-src data: is for the small inline icons browsers and uPlot use; frame-src 'self' for the 3D view.
DASHBOARD_CSP = "; ".join(
    [
        "default-src 'self'",
        "script-src 'self'",
        "style-src 'self'",
        "img-src 'self' data:",
        "connect-src 'self'",
        "frame-src 'self'",
        "object-src 'none'",
        "base-uri 'self'",
        "form-action 'self'",
        "frame-ancestors 'self'",
    ]
)

SECURITY_HEADERS = {
    "x-content-type-options": "nosniff",
    "referrer-policy": "same-origin",
    "x-frame-options": "SAMEORIGIN",  # frame-ancestors for browsers without CSP 2
    "cross-origin-resource-policy": "same-origin",  # no foreign page embeds our answers (script, img)
}


class SecurityHeaders:
    """Adds the Content-Security-Policy (unless the route set one) and SECURITY_HEADERS."""

    def __init__(self, app: ASGIApp, *, csp: str = DASHBOARD_CSP):
        self.app = app
        self.csp = csp

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                if "content-security-policy" not in headers:
                    headers["content-security-policy"] = self.csp
                for name, value in SECURITY_HEADERS.items():
                    if name not in headers:
                        headers[name] = value
            await send(message)

        await self.app(scope, receive, send_with_headers)
