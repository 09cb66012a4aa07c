"""Request guards of the annotate server (pure ASGI middleware).

- Host: only ``127.0.0.1``, ``localhost`` (any port): a page on another site that resolves its own
  name to 127.0.0.1 (DNS rebinding) is refused with 400.
- Writes (POST, PUT, DELETE): ``Content-Type: application/json`` required (415), which a cross-site
  form cannot send without a CORS preflight the server never grants; an ``Origin`` other than the
  server's own host is refused (403).
- Bodies larger than ``max_body`` bytes are refused with 413, by ``Content-Length`` or while reading.
"""

from __future__ import annotations

import json
from urllib.parse import urlsplit

__all__ = ["Guard", "LOOPBACK_HOSTS"]

LOOPBACK_HOSTS = ("127.0.0.1", "localhost")
WRITES = ("POST", "PUT", "PATCH", "DELETE")


def _host_name(value: str) -> str:
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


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
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        host = _host_name(headers.get("host", ""))
        if host not in self.hosts:
            return await _reply(send, 400, f"host {host!r} refused: this server answers on {', '.join(self.hosts)} only")
        if scope["method"] in WRITES:
            origin = headers.get("origin")
            if origin is not None and _host_name(urlsplit(origin).netloc) not in self.hosts:
                return await _reply(send, 403, f"origin {origin!r} refused")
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
