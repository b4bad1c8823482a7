"""Who may talk to the server: Host check, access token, cross-site request guard, headers.

- ``HostCheck``: on loopback only the loopback names are accepted in ``Host`` (against DNS
  rebinding): ``localhost`` and any loopback address literal (127.x.y.z, ``[::1]``).
- ``Guard``: every request that changes data (POST, PUT, PATCH, DELETE) must carry the
  header ``X-Sprayplan: 1`` (a page on another site cannot send a custom header without a
  CORS preflight, which this server never grants) and, when the browser says where it
  comes from (``Origin``, ``Sec-Fetch-Site``), come from this server's own origin. With an
  access token (off loopback), every request but the one-time login link must carry it:
  ``Authorization: Bearer TOKEN``, or the session cookie that the link sets.
- ``SecurityHeaders``: ``X-Content-Type-Options: nosniff`` on every response.
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import json
import secrets
import threading
import time
from pathlib import Path
from typing import Any

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Message, Receive, Scope, Send

CSRF_HEADER = "X-Sprayplan"
COOKIE = "sprayplan_session"
LOGIN_PATH = "/login/"
UNSAFE = frozenset({"POST", "PUT", "PATCH", "DELETE"})
LINK_TTL = 900.0  # s a one-time login link stays valid
MIN_TOKEN = 16  # characters


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback address literals (``127.0.0.1``, ``::1``, ...)."""
    h = host.strip().lower().strip("[]")
    if h == "localhost":
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


def host_name(value: str) -> str | None:
    """The host part of a ``Host`` header (``[::1]:8000`` -> ``::1``); None if malformed."""
    v = value.strip().lower()
    if not v:
        return None
    if v.startswith("["):
        end = v.find("]")
        if end < 0 or (v[end + 1:] and not v[end + 1:].startswith(":")):
            return None
        return v[1:end]
    if v.count(":") > 1:
        return None  # an IPv6 literal must be bracketed
    return v.split(":", 1)[0]


async def _deny(send: Send, status: int, detail: str, field: str | None,
                extra: list[tuple[bytes, bytes]] | None = None) -> None:
    body = json.dumps({"detail": detail, "field": field}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode()), *(extra or [])]})
    await send({"type": "http.response.body", "body": body})


class HostCheck:
    """Refuse (400) a ``Host`` header that is not a loopback name, or not in ``allowed``."""

    def __init__(self, app: ASGIApp, allowed: list[str] | None = None) -> None:
        self.app = app
        self.allowed = {h.lower().strip("[]") for h in allowed or []}

    def ok(self, host: str | None) -> bool:
        if host is None:
            return False
        return is_loopback(host) or host in self.allowed

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and not self.ok(host_name(Headers(scope=scope).get("host", ""))):
            await _deny(send, 400, "invalid Host header (this server answers to its loopback "
                        "names only)", "Host")
            return
        await self.app(scope, receive, send)


class Tokens:
    """The access token, the session cookie derived from it, and one-time login codes."""

    def __init__(self, token: str) -> None:
        if len(token) < MIN_TOKEN:
            raise ValueError(f"the access token must have at least {MIN_TOKEN} characters")
        self.token = token
        self.session = hmac.new(token.encode(), b"sprayplan-session", hashlib.sha256).hexdigest()
        self._codes: dict[str, float] = {}
        self._lock = threading.Lock()

    def new_code(self) -> str:
        """A login code that works once, within ``LINK_TTL`` seconds."""
        code = secrets.token_urlsafe(24)
        with self._lock:
            now = time.monotonic()
            self._codes = {c: t for c, t in self._codes.items() if t > now}
            self._codes[code] = now + LINK_TTL
        return code

    def login_url(self) -> str:
        """The path of a new one-time login link."""
        return LOGIN_PATH + self.new_code()

    def redeem(self, code: str) -> bool:
        with self._lock:
            expires = self._codes.pop(code, None)
        return expires is not None and expires > time.monotonic()

    def authorised(self, headers: Headers) -> bool:
        auth = headers.get("authorization", "")
        if auth[:7].lower() == "bearer " and hmac.compare_digest(auth[7:].strip().encode(),
                                                                 self.token.encode()):
            return True
        for part in headers.get("cookie", "").split(";"):
            name, _, value = part.strip().partition("=")
            if name == COOKIE and hmac.compare_digest(value.encode(), self.session.encode()):
                return True
        return False


def same_origin(headers: Headers, scheme: str) -> bool:
    """False when the browser says the request comes from another origin."""
    site = headers.get("sec-fetch-site")
    if site is not None and site not in ("same-origin", "none"):
        return False
    origin = headers.get("origin")
    if origin is None:
        return True
    host = headers.get("host", "").lower()
    return origin.lower() in (f"{scheme}://{host}", f"http://{host}", f"https://{host}")


class Guard:
    """The token (when set) and the cross-site request checks, before any route runs."""

    def __init__(self, app: ASGIApp, tokens: Tokens | None = None) -> None:
        self.app = app
        self.tokens = tokens

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)
        path: str = scope.get("path", "")
        if self.tokens is not None and not path.startswith(LOGIN_PATH) \
                and not self.tokens.authorised(headers):
            await _deny(send, 401, "an access token is needed: open the login link the server "
                        "printed at start-up, or send 'Authorization: Bearer TOKEN'",
                        "Authorization", [(b"www-authenticate", b'Bearer realm="sprayplan"')])
            return
        if scope.get("method", "GET") in UNSAFE:
            if not same_origin(headers, scope.get("scheme", "http")):
                await _deny(send, 403, "cross-origin request refused", "Origin")
                return
            if not headers.get(CSRF_HEADER.lower()):
                await _deny(send, 403, f"a request that changes data needs the header "
                            f"'{CSRF_HEADER}: 1'", CSRF_HEADER)
                return
        await self.app(scope, receive, send)


class SecurityHeaders:
    """``X-Content-Type-Options: nosniff`` on every response, errors included."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def with_headers(msg: Message) -> None:
            if msg["type"] == "http.response.start":
                hs: list[Any] = [h for h in msg.get("headers", [])
                                 if h[0].lower() != b"x-content-type-options"]
                hs.append((b"x-content-type-options", b"nosniff"))
                msg = {**msg, "headers": hs}
            await send(msg)

        await self.app(scope, receive, with_headers)


def serve_token(token_file: str | None, *, needed: bool) -> tuple[str | None, bool]:
    """The serve command's access token and whether it was generated: read from
    ``token_file``, else a new random one when ``needed`` (off loopback), else None."""
    from ..errors import InputError, Option

    if token_file is not None:
        try:
            token = Path(token_file).read_text(encoding="utf-8").strip()
        except (OSError, UnicodeDecodeError) as e:
            raise InputError(f"cannot read the token file: {e}", file=token_file,
                             field=Option("token_file")) from None
        if len(token) < MIN_TOKEN or any(c.isspace() for c in token):
            raise InputError(f"the token must be at least {MIN_TOKEN} characters, no spaces",
                             file=token_file, field=Option("token_file"))
        return token, False
    if needed:
        return secrets.token_urlsafe(32), True
    return None, False
