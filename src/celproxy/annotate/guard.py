"""Request guards of the annotate server (pure ASGI middleware).

- Headers: a request with two ``Host``, ``Origin`` or ``Content-Type`` headers is refused (400).
- Host: exactly ``127.0.0.1`` or ``localhost``, with no port or the server's own port, nothing else
  (``127.0.0.1:PORT@evil.com`` is refused): a page on another site that resolves its own name to
  127.0.0.1 (DNS rebinding) is refused with 400.
- Writes (POST, PUT, DELETE): ``Content-Type: application/json`` required (415), which a cross-site
  form cannot send without a CORS preflight the server never grants; an ``Origin`` other than the
  server's own, exactly (``http``, a loopback host, the server's port), is refused (403).
- Bodies larger than ``max_body`` bytes are refused with 413, by ``Content-Length`` or while reading.
"""

from __future__ import annotations

import json
import re

__all__ = ["Guard", "LOOPBACK_HOSTS"]

LOOPBACK_HOSTS = ("127.0.0.1", "localhost")
WRITES = ("POST", "PUT", "PATCH", "DELETE")
SINGLE = ("host", "origin", "content-type", "content-length")
_HOST = re.compile(r"(?P<name>[A-Za-z0-9.\-]+)(?::(?P<port>[0-9]{1,5}))?")


def _parse_host(value: str) -> tuple[str, int | None] | None:
    """``name[:port]`` of a Host header, or None when it is anything else."""
    m = _HOST.fullmatch(value)
    if m is None:
        return None
    return m["name"].lower(), None if m["port"] is None else int(m["port"])


async def _reply(send, status: int, message: str) -> None:
    body = json.dumps({"error": message}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})


class Guard:
    def __init__(self, app, *, max_body: int, hosts: tuple[str, ...] = LOOPBACK_HOSTS) -> None:
        self.app = app
        self.max_body = max_body
        self.hosts = hosts

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers: dict[str, str] = {}
        for k, v in scope.get("headers", []):
            name = k.decode("latin-1").lower()
            if name in headers and name in SINGLE:
                return await _reply(send, 400, f"two {name} headers refused")
            headers[name] = v.decode("latin-1")
        server_port = (scope.get("server") or (None, None))[1]
        parsed = _parse_host(headers.get("host", ""))
        if parsed is None or parsed[0] not in self.hosts or (
                parsed[1] is not None and server_port is not None and parsed[1] != server_port):
            return await _reply(send, 400, f"host {headers.get('host', '')!r} refused: this server answers on "
                                           f"{', '.join(self.hosts)} port {server_port} only")
        if scope["method"] in WRITES:
            origin = headers.get("origin")
            own = {f"http://{h}:{server_port}" for h in self.hosts} if server_port else {f"http://{h}" for h in self.hosts}
            if origin is not None and origin not in own:
                return await _reply(send, 403, f"origin {origin!r} refused: writes come from this server's own page only")
            ctype = headers.get("content-type", "").split(";")[0].strip().lower()
            if ctype != "application/json":
                return await _reply(send, 415, "expected Content-Type: application/json")
        length = headers.get("content-length")
        if length is not None:
            try:
                too_big = int(length) > self.max_body
            except ValueError:
                return await _reply(send, 400, "bad Content-Length")
            if too_big:
                return await _reply(send, 413, f"request body over {self.max_body} bytes")
        # read the body here (bounded), then hand it on
        chunks, size = [], 0
        while True:
            msg = await receive()
            if msg["type"] == "http.disconnect":
                return
            chunk = msg.get("body", b"")
            size += len(chunk)
            if size > self.max_body:
                return await _reply(send, 413, f"request body over {self.max_body} bytes")
            chunks.append(chunk)
            if not msg.get("more_body", False):
                break
        body = b"".join(chunks)
        sent = False

        async def replay():
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        return await self.app(scope, replay, send)
