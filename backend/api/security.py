"""The console's door policy, enforced in one place (README, "Security": the policy table).

One :class:`DoorPolicy`, built from the settings, decides for every HTTP request and every
WebSocket handshake of the console (:class:`DoorGuard`, a pure ASGI middleware, so it covers
every route, including routes added later) and of the viser view (``backend/viewer/guard.py``
asks the same policy):

1. ``Host`` must be a name the console serves (loopback names, the bound address, the
   machine's host name, the ``allowed_hosts`` setting; any IP literal when bound to a
   wildcard address). A foreign ``Host`` is how DNS rebinding reaches a loopback service.
   Refused: 403.
2. ``OPTIONS`` answers 204 with the ``Allow`` methods of the path and no CORS headers, so a
   preflight from another origin fails in the browser.
3. A browser request from another origin is refused: every state-changing request (POST,
   PUT, PATCH, DELETE) and every WebSocket handshake whose ``Origin`` is present must come
   from the origin of the page the console serves (``http(s)://<Host>``); ``Origin: null``
   (sandboxed frames, local files) and ``Sec-Fetch-Site: cross-site`` are refused. Clients
   that are not browsers (curl, rotctl, scripts) send no ``Origin`` and pass. Refused: 403.
4. With a token, every request under ``/api``, ``/docs``, ``/redoc``, ``/openapi.json`` needs
   it, in the ``Authorization: Bearer TOKEN`` header only (a token in a URL ends up in logs,
   history and Referer headers). Browsers cannot set headers on a WebSocket, so the handshake
   may carry it as a subprotocol instead: ``Sec-WebSocket-Protocol: pedestal,
   pedestal.bearer.<base64url(TOKEN)>``; the server selects ``pedestal`` and never echoes the
   token. Missing or wrong: 401. Tokens are compared in constant time.

The dashboard's static files pass checks 3 and 4 (they hold no data and move nothing).
"""

from __future__ import annotations

import base64
import binascii
import hmac
import ipaddress
import json
import re
import socket
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from urllib.parse import urlsplit

from starlette.types import ASGIApp, Receive, Scope, Send

from backend.settings import Settings

PROTECTED_PREFIXES = ("/api", "/docs", "/redoc", "/openapi.json")
STATE_CHANGING_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
WS_SUBPROTOCOL = "pedestal"
WS_TOKEN_PREFIX = "pedestal.bearer."
LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})
WILDCARD_HOSTS = frozenset({"0.0.0.0", "::", ""})


@dataclass(frozen=True, slots=True)
class Refusal:
    """Why a request is refused: the HTTP status (401 or 403) and a sentence."""

    status: int
    detail: str


def _host_name(host_header: str) -> str | None:
    """The name in a ``Host`` header without its port (``[::1]:8000`` -> ``::1``)."""
    host = host_header.strip().lower()
    if not host:
        return None
    if host.startswith("["):
        end = host.find("]")
        return host[1:end] if end > 0 else None
    name, _, port = host.rpartition(":") if host.count(":") == 1 else (host, "", "")
    if port and not port.isdigit():
        return None
    return name


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def ws_token_subprotocol(token: str) -> str:
    """The subprotocol that carries ``token`` on a browser's WebSocket handshake."""
    return WS_TOKEN_PREFIX + base64.urlsafe_b64encode(token.encode()).decode().rstrip("=")


def _token_of_subprotocol(value: str) -> bytes | None:
    encoded = value.strip()[len(WS_TOKEN_PREFIX):]
    try:
        return base64.urlsafe_b64decode(encoded + "=" * (-len(encoded) % 4))
    except (binascii.Error, ValueError):
        return None


@dataclass(frozen=True, slots=True)
class DoorPolicy:
    """Which requests the console's doors take (module docstring); one per running console."""

    token: bytes | None
    host_names: frozenset[str]
    any_ip_host: bool

    @classmethod
    def build(
        cls, *, token: str | None, bind_host: str, allowed_hosts: Iterable[str] = ()
    ) -> DoorPolicy:
        names = set(LOOPBACK_NAMES)
        names.update(h.strip().lower().strip("[]") for h in allowed_hosts if h.strip())
        bind = bind_host.strip().lower().strip("[]")
        if bind not in WILDCARD_HOSTS:
            names.add(bind)
        hostname = socket.gethostname().lower()
        names.update({hostname, hostname.split(".")[0]})
        return cls(
            token=token.encode() if token else None,
            host_names=frozenset(names),
            any_ip_host=bind in WILDCARD_HOSTS,
        )

    def host_allowed(self, host_header: str | None) -> bool:
        """A request without ``Host`` (HTTP/1.0, raw ASGI) is not a browser's: allowed."""
        if host_header is None:
            return True
        name = _host_name(host_header)
        if name is None:
            return False
        if name.startswith("127.") and _is_ip(name):
            return True
        return name in self.host_names or (self.any_ip_host and _is_ip(name))

    @staticmethod
    def same_origin(origin: str, host_header: str | None) -> bool:
        """``Origin`` is the console's own page: ``http(s)://`` + the ``Host`` it asked."""
        if host_header is None:
            return False
        try:
            parts = urlsplit(origin.strip())
        except ValueError:
            return False
        return parts.scheme in ("http", "https") and parts.netloc.lower() == (
            host_header.strip().lower()
        )

    def refuse_browser(self, method: str, headers: Mapping[str, str], *, websocket: bool) -> (
        Refusal | None
    ):
        """Checks 1 and 3 of the module docstring (``headers``: lower-case names)."""
        host = headers.get("host")
        if host is not None and not self.host_allowed(host):  # no Host: allowed
            return Refusal(403, f"Host {host[:80]!r} is not a name this console serves; "
                           "add it to the allowed_hosts setting")  # fmt: skip
        if not (websocket or method.upper() in STATE_CHANGING_METHODS):
            return None
        if headers.get("sec-fetch-site", "").lower() == "cross-site":
            return Refusal(403, "refused: a request from another site's page")
        origin = headers.get("origin")
        if origin is not None and not self.same_origin(origin, host):
            return Refusal(403, f"refused: Origin {origin[:80]!r} is not this console's page")
        return None

    def authorised(self, headers: Mapping[str, str], subprotocols: Iterable[str] = ()) -> bool:
        """Check 4: the bearer token in ``Authorization`` or (WebSocket) a subprotocol."""
        if self.token is None:
            return True
        scheme, _, credential = headers.get("authorization", "").partition(" ")
        if scheme.lower() == "bearer" and hmac.compare_digest(
            credential.strip().encode(), self.token
        ):
            return True
        for proto in subprotocols:
            if proto.strip().startswith(WS_TOKEN_PREFIX):
                given = _token_of_subprotocol(proto)
                if given is not None and hmac.compare_digest(given, self.token):
                    return True
        return False


def policy_for(settings: Settings) -> DoorPolicy:
    """The policy of a console run with these settings (the same for the API and viser)."""
    names = [h for h in settings.allowed_hosts.split(",") if h.strip()]
    return DoorPolicy.build(token=settings.token, bind_host=settings.host, allowed_hosts=names)


def rotctld_allowed(settings: Settings) -> bool:
    """rotctld's door (its protocol has no authentication; it binds loopback only, and its
    ``R`` never clears an estop or a fault): without a token it is on by default; with a token
    it is off unless the operator turned it on explicitly (``--rotctld``, ``PEDESTAL_ROTCTLD``,
    ``rotctld = true``), accepting that local processes may point the pedestal."""
    if not settings.rotctld:
        return False
    return settings.token is None or settings.sources.get("rotctld") != "default"


def _headers(scope: Scope) -> dict[str, str]:
    return {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", ())}


class DoorGuard:
    """ASGI middleware applying :class:`DoorPolicy` to every request and handshake."""

    def __init__(self, app: ASGIApp, *, policy: DoorPolicy) -> None:
        self.app = app
        self.policy = policy
        self._paths: list[tuple[re.Pattern[str], list[str]]] | None = None

    def _allowed_methods(self, scope: Scope, *, api_only: bool = False) -> list[str]:
        """The methods the OpenAPI schema documents for this path (static files: GET, HEAD),
        for the ``Allow`` header of an OPTIONS answer."""
        if self._paths is None:
            app = scope.get("app")
            paths = app.openapi()["paths"] if app is not None else {}
            self._paths = [
                (re.compile("^" + re.sub(r"\\\{[^/]+?\\\}", "[^/]+", re.escape(t)) + "$"),
                 sorted(m.upper() for m in ops))
                for t, ops in paths.items()
            ]  # fmt: skip
        for pattern, methods in self._paths:
            if pattern.match(scope["path"]):
                return [*methods, "OPTIONS"]
        return [] if api_only else ["GET", "HEAD", "OPTIONS"]

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        websocket = scope["type"] == "websocket"
        method = "GET" if websocket else scope["method"]
        headers = _headers(scope)
        refusal = self.policy.refuse_browser(method, headers, websocket=websocket)
        if refusal is None and method == "OPTIONS":
            await _options(send, 204, self._allowed_methods(scope))
            return
        if refusal is None and not websocket and scope["path"].startswith("/api/"):
            allowed = self._allowed_methods(scope, api_only=True)
            if allowed and method not in allowed and not (method == "HEAD" and "GET" in allowed):
                await _options(send, 405, allowed)
                return
        if refusal is None and scope["path"].startswith(PROTECTED_PREFIXES):
            subprotocols = scope.get("subprotocols", ()) if websocket else ()
            if not self.policy.authorised(headers, subprotocols):
                refusal = Refusal(
                    401,
                    "missing or wrong token: send Authorization: Bearer TOKEN (on the "
                    f"WebSocket, or the subprotocol {WS_TOKEN_PREFIX}<base64url(TOKEN)>)",
                )
        if refusal is None:
            await self.app(scope, receive, send)
            return
        await _refuse(scope, receive, send, refusal)


async def _options(send: Send, status: int, methods: list[str]) -> None:
    """204 to OPTIONS (no CORS headers: a cross-origin preflight fails), 405 to a method the
    path does not have; both with ``Allow``."""
    body = b"" if status == 204 else json.dumps(
        {"detail": f"method not allowed here; allowed: {', '.join(methods)}"}).encode()
    headers = [(b"allow", ", ".join(methods).encode())]
    if body:
        headers += [(b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode())]
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


async def _refuse(scope: Scope, receive: Receive, send: Send, refusal: Refusal) -> None:
    body = json.dumps({"detail": refusal.detail}).encode()
    headers = [
        (b"content-type", b"application/json"),
        (b"content-length", str(len(body)).encode()),
    ]
    if refusal.status == 401:
        headers.append((b"www-authenticate", b"Bearer"))
    if scope["type"] == "http":
        await send({"type": "http.response.start", "status": refusal.status, "headers": headers})
        await send({"type": "http.response.body", "body": body})
        return
    await receive()  # websocket.connect
    if "websocket.http.response" in scope.get("extensions", {}):
        await send({"type": "websocket.http.response.start", "status": refusal.status,
                    "headers": headers})  # fmt: skip
        await send({"type": "websocket.http.response.body", "body": body})
    else:
        await send({"type": "websocket.close", "code": 1008, "reason": refusal.detail[:100]})
