"""Nothing but the page this workbench served may drive it: the page can make the computer
type and click. One ASGI middleware, before any route:

- the Host header must be ``127.0.0.1:PORT`` or ``localhost:PORT`` (DNS rebinding): else 403;
- every request needs the token: the first visit (``/?token=T``) trades it for an HttpOnly,
  SameSite=Strict cookie; the JSON API also takes ``Authorization: Bearer T``, the WebSocket
  ``?token=T`` (scripts); else 401;
- a state-changing request (not GET, HEAD, OPTIONS) or a WebSocket upgrade that carries an
  Origin other than the app's own is refused with 403 before anything happens (CSRF,
  cross-site WebSocket hijacking); a script with the Bearer token and no Origin is let in.
"""

from __future__ import annotations

import hmac
import secrets
from http.cookies import SimpleCookie
from urllib.parse import parse_qs

from starlette.datastructures import Headers
from starlette.responses import PlainTextResponse, RedirectResponse

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})


def new_token() -> str:
    """A fresh random token (256 bits), for one start of the workbench."""
    return secrets.token_urlsafe(32)


class Guard:
    """The ASGI middleware that applies the rules above to every HTTP request and WebSocket."""

    def __init__(self, app, *, token: str, port: int):
        self.app = app
        self.token = token
        self.port = port
        self.hosts = {f"127.0.0.1:{port}", f"localhost:{port}"}
        self.origins = {f"http://{h}" for h in self.hosts}
        self.cookie = f"wisp_hmi_{port}"

    def _matches(self, given: str | None) -> bool:
        return bool(given) and hmac.compare_digest(given.encode(), self.token.encode())

    def _authorised(self, headers: Headers, query: dict, *, websocket: bool, path: str) -> bool:
        cookie = SimpleCookie(headers.get("cookie", ""))
        if self.cookie in cookie and self._matches(cookie[self.cookie].value):
            return True
        auth = headers.get("authorization", "")
        if path.startswith("/api/") and auth.lower().startswith("bearer ") and self._matches(auth[7:].strip()):
            return True
        return websocket and self._matches((query.get("token") or [None])[0])

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        websocket = scope["type"] == "websocket"
        headers = Headers(scope=scope)
        path = scope.get("path", "")
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        refusal = None
        if headers.get("host", "") not in self.hosts:
            refusal = (403, "this workbench answers only at 127.0.0.1 or localhost on its own port")
        elif (websocket or scope.get("method", "GET") not in SAFE_METHODS) and \
                "origin" in headers and headers["origin"] not in self.origins:
            refusal = (403, "a page of another site may not drive this workbench")
        elif not websocket and path == "/" and self._matches((query.get("token") or [None])[0]):
            # the first visit: the token becomes a cookie, and leaves the address bar
            response = RedirectResponse("/", status_code=303)
            response.set_cookie(self.cookie, self.token, httponly=True, samesite="strict", path="/")
            return await response(scope, receive, send)
        elif not self._authorised(headers, query, websocket=websocket, path=path):
            refusal = (401, "open the address that hmi ui printed (it carries the token)")
        if refusal is None:
            return await self.app(scope, receive, send)
        if websocket:
            await receive()  # websocket.connect; closing before accepting answers 403
            return await send({"type": "websocket.close", "code": 1008})
        response = PlainTextResponse(refusal[1] + "\n", status_code=refusal[0])
        return await response(scope, receive, send)
