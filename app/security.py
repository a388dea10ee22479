"""Who may talk to the server: loopback by default, a token otherwise, same-origin only.

One ASGI middleware (:class:`SecurityMiddleware`) applies these rules to every
HTTP request and WebSocket handshake, before any route runs:

* **Host** — on a loopback bind the ``Host`` header must name a loopback host
  (``localhost``, ``127.0.0.1``, ``[::1]``): a page on another site that
  re-points its DNS name at 127.0.0.1 is refused (DNS rebinding).
* **Token** — when the server was started with a token (required for a
  non-loopback ``--host``), every request must carry it: header
  ``Authorization: Bearer <t>`` or ``X-Kilobot-Token: <t>``, cookie
  ``kilobot_token``, or query ``?token=<t>`` (the browser's first visit; the
  answer then sets the cookie).
* **Origin** — a WebSocket handshake, or a state-changing HTTP request, whose
  ``Origin`` is not this server is refused *before* it is accepted (Starlette's
  CORS middleware does not cover WebSockets and uvicorn checks nothing).
* **Body size** — a request body larger than ``max_body`` bytes is answered 413.

The 3D view has no port of its own (its viser server listens on a private Unix
socket that wants a per-process secret, :mod:`app.scene3d`): it is reached only
through the app's ``/viser`` proxy, so these rules are its rules too.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import re
from dataclasses import dataclass, field
from http.cookies import SimpleCookie
from urllib.parse import parse_qs, urlencode, urlsplit

LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1", "[::1]"}

CSP = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
       "img-src 'self' data: blob:; font-src 'self' data:; connect-src 'self'; "
       "frame-src 'self'; worker-src 'self' blob:; object-src 'none'; base-uri 'none'; "
       "form-action 'self'; frame-ancestors 'none'")
"""Content-Security-Policy of every answer that sets none itself: this server's own
scripts only, nothing from another site, and no page may frame it."""
CSP_3D = ("default-src 'self'; script-src 'self' 'unsafe-inline' 'unsafe-eval' blob: "
          "'wasm-unsafe-eval'; style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; "
          "font-src 'self' data:; connect-src 'self' data: blob:; worker-src 'self' blob:; "
          "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'self'")
"""The 3D view's page (``/viser/``): viser's client is one inline, self-unpacking script,
and the editor shows it in a frame — so inline scripts are allowed and framing by this
server's own pages only; still nothing is loaded from, or sent to, another site."""
TOKEN_COOKIE = "kilobot_token"
DEFAULT_MAX_BODY = 2 * 1024 * 1024


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address) is this machine only."""
    h = host.strip("[]").lower()
    if h == "localhost":
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


@dataclass
class SecurityConfig:
    """The rules the middleware enforces."""

    host: str = "127.0.0.1"
    """The address the server is bound to."""
    token: str | None = None
    """Shared secret every request must carry; None means no token check (loopback only)."""
    max_body: int = DEFAULT_MAX_BODY
    """Largest accepted request body in bytes."""
    extra_hosts: set[str] = field(default_factory=set)
    """More host names accepted in ``Host`` (e.g. ``testserver`` for the test client)."""

    def check(self) -> None:
        """Refuse an unsafe set-up: a non-loopback bind without a token."""
        if not is_loopback(self.host) and not self.token:
            raise ValueError(
                f"--host {self.host} is reachable from other machines: give --token "
                "(or KILOBOT_TOKEN) so that only people who know it can use the IDE"
            )


_HOST_RE = re.compile(r"^(?:\[(?P<v6>[0-9a-f.]*:[0-9a-f:.]*)\]|(?P<name>[a-z0-9.\-]+))(?::\d{1,5})?$")


def _host_name(host_header: str) -> str:
    """``Host`` header without its port (IPv6 brackets kept off); ``""`` when it is not
    a well-formed ``host[:port]`` (``[::1]evil``, ``localhost@evil``, spaces…)."""
    m = _HOST_RE.match(host_header.strip().lower())
    if not m:
        return ""
    return m.group("v6") or m.group("name")


class SecurityMiddleware:
    """ASGI middleware enforcing :class:`SecurityConfig` (see the module doc)."""

    def __init__(self, app, config: SecurityConfig):
        self.app = app
        self.config = config

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        problem = self._problem(scope, headers)
        if problem:
            status, message = problem
            return await self._refuse(scope, receive, send, status, message)
        set_cookie = None
        if self.config.token:
            query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
            if query.get("token", [None])[0] and scope["type"] == "http":
                set_cookie = self.config.token
                if self._is_navigation(scope, headers):
                    # A browser's first visit: set the cookie and go to the same address
                    # without the token, so it stays neither in the address bar nor in
                    # the history (nor in a Referer).
                    return await self._redirect_without_token(scope, send)
        if scope["type"] == "http":
            send = self._wrap_send(send, set_cookie, scope.get("path", ""))
            receive = await self._read_body(receive, headers)
            if receive is None:
                return await self._refuse(
                    scope, None, send, 413,
                    f"request body too large (limit {self.config.max_body} bytes)")
        return await self.app(scope, receive, send)

    # ------------------------------------------------------------------ checks

    def _problem(self, scope, headers: dict[str, str]) -> tuple[int, str] | None:
        cfg = self.config
        host_header = headers.get("host", "")
        host = _host_name(host_header)
        if is_loopback(cfg.host):
            if not (is_loopback(host) or host in cfg.extra_hosts):
                return 421, (f"host {host_header!r} refused: this server answers only to "
                             "localhost / 127.0.0.1")
        if cfg.token and not self._has_token(scope, headers):
            return 401, ("a token is required: open the URL printed by `kilobot serve` "
                         "(it ends in ?token=...) or send the X-Kilobot-Token header")
        origin = headers.get("origin")
        unsafe = scope["type"] == "websocket" or scope.get("method") not in (
            "GET", "HEAD", "OPTIONS")
        if origin and unsafe:
            o = urlsplit(origin)
            if origin == "null" or (o.netloc or "").lower() != host_header.strip().lower():
                return 403, f"origin {origin!r} refused: only pages of this server may connect"
        return None

    def _has_token(self, scope, headers: dict[str, str]) -> bool:
        want = self.config.token or ""
        cands = []
        auth = headers.get("authorization", "")
        if auth.lower().startswith("bearer "):
            cands.append(auth[7:].strip())
        if "x-kilobot-token" in headers:
            cands.append(headers["x-kilobot-token"])
        if "cookie" in headers:
            c = SimpleCookie()
            try:
                c.load(headers["cookie"])
            except Exception:
                pass
            if TOKEN_COOKIE in c:
                cands.append(c[TOKEN_COOKIE].value)
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        cands += query.get("token", [])
        return any(hmac.compare_digest(c.encode(), want.encode()) for c in cands)

    # ------------------------------------------------------------------ plumbing

    @staticmethod
    def _is_navigation(scope, headers: dict[str, str]) -> bool:
        """A browser loading a page (not a script or an API client asking for JSON)."""
        if scope.get("method") not in ("GET", "HEAD"):
            return False
        mode = headers.get("sec-fetch-mode")
        if mode is not None:
            return mode == "navigate"
        return "text/html" in headers.get("accept", "")

    def _cookie(self, token: str) -> bytes:
        return f"{TOKEN_COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict".encode("latin-1")

    async def _redirect_without_token(self, scope, send) -> None:
        pairs = [(k, v) for k, v in parse_qs(scope.get("query_string", b"").decode("latin-1"),
                                              keep_blank_values=True).items() if k != "token"]
        query = urlencode([(k, x) for k, vs in pairs for x in vs])
        path = scope.get("raw_path") or scope.get("path", "/").encode("utf-8")
        location = (scope.get("root_path", "").encode("utf-8") + path
                    + (b"?" + query.encode("latin-1") if query else b""))
        body = json.dumps({"detail": "token accepted; continue without it in the address"}
                          ).encode()
        await send({"type": "http.response.start", "status": 303,
                    "headers": [(b"location", location or b"/"),
                                (b"set-cookie", self._cookie(self.config.token or "")),
                                (b"cache-control", b"no-store"),
                                (b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode()),
                                *self._page_headers(scope.get("path", ""))]})
        await send({"type": "http.response.body", "body": body})

    @staticmethod
    def _page_headers(path: str) -> list[tuple[bytes, bytes]]:
        """Headers every answer gets (unless the route set its own): no framing by other
        sites, a Content-Security-Policy, no MIME sniffing, no Referer."""
        viser = path.startswith("/viser")
        return [(b"x-frame-options", b"SAMEORIGIN" if viser else b"DENY"),
                (b"content-security-policy", (CSP_3D if viser else CSP).encode()),
                (b"x-content-type-options", b"nosniff"),
                (b"referrer-policy", b"no-referrer")]

    def _wrap_send(self, send, cookie_token: str | None, path: str = ""):
        extra = self._page_headers(path)

        async def wrapped(message):
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                have = {k.lower() for k, _ in headers}
                headers += [(k, v) for k, v in extra if k not in have]
                if cookie_token:
                    headers.append((b"set-cookie", self._cookie(cookie_token)))
                message = {**message, "headers": headers}
            await send(message)

        return wrapped

    async def _read_body(self, receive, headers):
        """Read the whole body (up to the limit) first; None when it is too large."""
        limit = self.config.max_body
        try:
            declared = int(headers.get("content-length", "0") or 0)
        except ValueError:
            declared = 0
        if declared > limit:
            return None
        chunks, size = [], 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                chunks.append(message)
                break
            body = message.get("body", b"")
            size += len(body)
            if size > limit:
                return None
            chunks.append(body)
            if not message.get("more_body", False):
                break
        body = b"".join(c for c in chunks if isinstance(c, bytes))
        replay = [{"type": "http.request", "body": body, "more_body": False}]
        replay += [c for c in chunks if isinstance(c, dict)]

        async def replayed():
            if replay:
                return replay.pop(0)
            return await receive()

        return replayed

    async def _refuse(self, scope, receive, send, status: int, message: str):
        from app.routers.schemas import error_detail  # the shape of every error answer

        if scope["type"] == "websocket":
            # Refuse the handshake before accepting: the client sees an HTTP error.
            await receive()  # websocket.connect
            if "websocket.http.response" not in scope.get("extensions", {}):
                await send({"type": "websocket.close", "code": 1008, "reason": message[:120]})
                return
            await send({"type": "websocket.http.response.start", "status": status,
                        "headers": [(b"content-type", b"application/json")]})
            await send({"type": "websocket.http.response.body",
                        "body": json.dumps({"detail": error_detail(status, message)}).encode()})
            return
        body = json.dumps({"detail": error_detail(status, message)}).encode()
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode()),
                                *self._page_headers(scope.get("path", ""))]})
        await send({"type": "http.response.body", "body": body})


class BodyTooLarge(Exception):
    """A request body went past the limit (answered 413)."""
