"""Host and Origin checks: a request must name this server (its `Host`), and a browser's request
must come from one of its pages (its `Origin`).

Without them, a page on any web site can reach a service bound to 127.0.0.1 through the user's
browser by DNS rebinding (a name of the attacker's that resolves to 127.0.0.1 after the page
has loaded) and run jobs or read results. The names allowed are the bound address and
localhost by default, more with `mountopt serve --allowed-host NAME`.
"""

from __future__ import annotations

import socket
from urllib.parse import urlsplit

from fastapi.responses import JSONResponse

LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
WILDCARDS = ("0.0.0.0", "::", "")


def default_allowed(bound: str) -> tuple[str, ...]:
    """The bound address and localhost; a wildcard address (0.0.0.0) adds this machine's
    names (other names, e.g. behind a proxy, must be given with --allowed-host)."""
    names = [bound, *LOOPBACK_NAMES]
    if bound in WILDCARDS:
        names = [n for n in names if n not in WILDCARDS]
        names += [socket.gethostname(), socket.getfqdn()]
    return tuple(dict.fromkeys(normal(n) for n in names if n))


def normal(name: str) -> str:
    return name.strip().lower().rstrip(".").strip("[]")


def host_of(header: str) -> str:
    """The host of a Host header: 'localhost:8000' → 'localhost', '[::1]:80' → '::1'."""
    header = header.strip()
    if header.startswith("["):
        return normal(header[1:].split("]", 1)[0])
    if header.count(":") == 1:
        header = header.split(":", 1)[0]
    return normal(header)


class HostCheck:
    """ASGI middleware: 400 for a Host not allowed, 403 for an Origin not allowed (checked
    before anything else, on every route). `allowed` may hold "*" (any host)."""

    def __init__(self, app, allowed: tuple[str, ...]):
        self.app = app
        self.any = "*" in allowed
        self.allowed = frozenset(normal(a) for a in allowed if a != "*")

    async def __call__(self, scope, receive, send):
        if scope["type"] in ("http", "websocket") and not self.any:
            headers = dict(scope["headers"])
            refusal = self.refusal(headers.get(b"host", b"").decode("latin-1"),
                                   headers.get(b"origin"))
            if refusal:
                return await JSONResponse({"detail": refusal[1]}, refusal[0])(
                    scope, receive, send)
        return await self.app(scope, receive, send)

    def refusal(self, host: str, origin: bytes | None) -> tuple[int, str] | None:
        shown = ", ".join(sorted(self.allowed))
        if host_of(host) not in self.allowed:
            return 400, (f"Host {host[:80]!r}: not a name of this server (allowed: {shown}; "
                         "start it with --allowed-host NAME to add one)")
        if origin is not None:
            text = origin.decode("latin-1")
            try:
                parts = urlsplit(text)
                origin_host = normal(parts.hostname or "")
            except ValueError:
                parts, origin_host = None, ""
            if parts is None or parts.scheme not in ("http", "https") or \
                    origin_host not in self.allowed:
                return 403, (f"Origin {text[:80]!r}: requests from other sites' pages are "
                             f"refused (allowed hosts: {shown})")
        return None
