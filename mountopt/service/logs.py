"""Structured logs: one JSON object a line on stderr, with the request id (every HTTP request;
a client's `X-Request-ID` is kept if it is a plain token, else one is made and sent back) and
the job id (requests on a job, and the workers' job events)."""

from __future__ import annotations

import json
import re
import secrets
import sys
import time

_PLAIN = re.compile(r"^[A-Za-z0-9._-]{1,64}$")
_JOB_PATH = re.compile(r"/jobs/([0-9a-f]{32})(?:/|$)")


def log(event: str, **fields) -> None:
    line = {"ts": round(time.time(), 3), "event": event, **fields}
    try:
        sys.stderr.write(json.dumps(line, default=str) + "\n")
        sys.stderr.flush()
    except (OSError, ValueError):  # stderr gone: logs are not worth failing a request for
        pass


class RequestLog:
    """ASGI middleware: a request id on every request and answer, one `request` log line per
    answer (method, path, status, milliseconds, job id), answers counted for /metrics."""

    def __init__(self, app, counts=None):
        self.app, self.counts = app, counts

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        given = dict(scope["headers"]).get(b"x-request-id", b"").decode("latin-1")
        rid = given if _PLAIN.match(given) else secrets.token_hex(8)
        scope.setdefault("state", {})["request_id"] = rid
        start, seen = time.perf_counter(), {}

        async def send_with_id(message):
            if message["type"] == "http.response.start":
                seen["status"] = message["status"]
                headers = list(message.get("headers", []))
                headers.append((b"x-request-id", rid.encode()))
                for key, value in headers:
                    if key.lower() == b"location":
                        seen["location"] = value.decode("latin-1")
                message = {**message, "headers": headers}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        finally:
            status = seen.get("status", 500)
            if self.counts is not None:
                self.counts.add(status)
            path = scope.get("path", "")
            job = _JOB_PATH.search(seen.get("location", "") or path)
            log("request", request_id=rid, method=scope.get("method"), path=path[:200],
                status=status, ms=round((time.perf_counter() - start) * 1000, 1),
                job_id=job.group(1) if job else None)
