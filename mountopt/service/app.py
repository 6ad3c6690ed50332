"""The HTTP API (FastAPI): jobs under /v1, OpenAPI docs at /docs, the results page at /.

Every answer to bad input is a 4xx with a one-line `detail` (and `errors` with key paths where
there are several), never a 500 with a traceback.
"""

from __future__ import annotations

import asyncio
import hashlib
import json
import secrets
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from urllib.parse import unquote

import anyio
import anyio.to_thread
from fastapi import APIRouter, Depends, FastAPI, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, ValidationError
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException

from mountopt.service import jobspec, metrics, page
from mountopt.service.hosts import LOOPBACK_NAMES, HostCheck
from mountopt.service.jobspec import JobRequest, RequestError, ValidateRequest
from mountopt.service.logs import RequestLog
from mountopt.service.notify import FinishWatch
from mountopt.service.store import FINAL, STATUSES, IdempotencyConflict, Job, QueueFull, Store

COOKIE = "mountopt_token"
# problems validated at once (threads; the rest wait their turn), in two lanes: a flood of
# large bodies (seconds of YAML composing each) queues in its own lane, not before the rest
VALIDATIONS_AT_ONCE = {"small": 2, "large": 1}
LARGE_BODY_BYTES = 256 * 1024  # a problem file is ~30 kB


@dataclass(frozen=True)
class Settings:
    data: Path
    token: str | None = None
    queue_limit: int = 1000
    max_request_bytes: int = 2 * 1024 * 1024
    time_limit_s: float = 900.0
    workers: int = 1
    dask_scheduler: str | None = None
    allowed_hosts: tuple[str, ...] = LOOPBACK_NAMES  # Host/Origin names served (hosts.py)


class ErrorItem(BaseModel):
    path: str
    message: str


class ErrorBody(BaseModel):
    """Every 4xx answer: a one-line `detail`, and `errors` with key paths where there are
    several."""
    detail: str
    errors: list[ErrorItem] | None = None


def _errors(**codes: str) -> dict:
    return {int(code[1:]): {"model": ErrorBody, "description": why} for code, why in codes.items()}


# answers any route can give (middleware: Host/Origin, body size)
COMMON = _errors(_400="malformed request (JSON, Content-Length), or a Host that is not a name "
                 "of this server", _403="an Origin (another site's page) not allowed",
                 _413="request body over --max-request-bytes")
V1 = COMMON | _errors(_401="missing or wrong token (a server started with --token)",
                      _422="invalid parameters or body: every error with its key path")
NO_JOB = _errors(_404="no such job")


def create_app(settings: Settings) -> FastAPI:
    store = Store(settings.data)
    app = FastAPI(title="mountopt", version=_version(), description=__doc__,
                  docs_url="/docs", redoc_url=None)
    app.state.store, app.state.settings = store, settings
    _install_error_handlers(app)
    app.add_middleware(_ContentLengthLimit, limit=settings.max_request_bytes)
    app.add_middleware(HostCheck, allowed=settings.allowed_hosts)  # before anything else
    app.state.http_counts = metrics.HttpCounts()
    app.add_middleware(RequestLog, counts=app.state.http_counts)  # outermost: logs them all

    def authorised(request: Request) -> None:
        if settings.token is None:
            return
        header = request.headers.get("authorization", "")
        given = header[7:] if header.lower().startswith("bearer ") else \
            unquote(request.cookies.get(COOKIE, ""))
        if not secrets.compare_digest(given.encode(), settings.token.encode()):
            raise HTTPException(401, "missing or wrong token: send `Authorization: Bearer "
                                "TOKEN` (the token the server was started with)",
                                headers={"WWW-Authenticate": "Bearer"})

    v1 = APIRouter(prefix="/v1", dependencies=[Depends(authorised)], responses=V1)

    @app.get("/healthz", tags=["service"], responses=COMMON)
    def healthz():
        """200 when the service can run jobs; 503 with `problem` when its workers cannot
        start (they die before they are ready, again and again)."""
        supervisor = getattr(app.state, "supervisor", None)
        health = supervisor.health() if supervisor else {"healthy": True, "problem": None}
        body = {"status": "ok" if health["healthy"] else "unhealthy",
                "problem": health["problem"], "jobs": store.counts(),
                "workers": settings.workers,
                "workers_ready": health.get("ready"), "worker_restarts": health.get("restarts"),
                "worker_pids": supervisor.pids() if supervisor else [],
                "executor": "dask" if settings.dask_scheduler else "local processes"}
        return JSONResponse(body, status_code=200 if health["healthy"] else 503)

    @app.get("/metrics", tags=["service"], dependencies=[Depends(authorised)],
             response_class=Response, responses={200: {"content": {metrics.CONTENT_TYPE: {}},
                                                       "description": "Prometheus text"}}
             | COMMON | _errors(_401="missing or wrong token (a server started with --token)"))
    def get_metrics():
        """Jobs by state, queue depth, run-time histogram, requeues, worker restarts, HTTP
        answers, in the Prometheus text format."""
        supervisor = getattr(app.state, "supervisor", None)
        text = metrics.render(store, workers=settings.workers,
                              worker_pids=supervisor.pids() if supervisor else [],
                              worker_restarts=supervisor.restarts if supervisor else 0,
                              http=app.state.http_counts.snapshot())
        return Response(text, media_type=metrics.CONTENT_TYPE)

    @v1.get("/schema", tags=["problems"])
    def schema():
        """The JSON schema of problem files (as `mountopt schema`)."""
        from mountopt.cmd_schema import problem_schema

        return problem_schema()

    @v1.post("/validate", tags=["problems"], openapi_extra=_body(ValidateRequest),
             responses=_errors(_415="Content-Type not application/json"))
    async def validate(request: Request):
        """200 with the problem's name and unit warnings, or 422 with every error."""
        raw = await _json_body(request, settings)
        return await _checked(request, _validate, raw)

    @v1.post("/jobs", status_code=202, tags=["jobs"], openapi_extra=_body(JobRequest),
             responses={200: {"description": "the job an Idempotency-Key made before"}}
             | _errors(_409="Idempotency-Key reused with another body",
                       _415="Content-Type not application/json",
                       _429="queue full (see Retry-After)"))
    async def submit(request: Request):
        """Queue `command` on `problem`: 202 with the job's id, status and links."""
        raw = await _json_body(request, settings)
        return await _checked(request, _submit, raw, request.headers.get("idempotency-key"))

    lanes = {lane: anyio.CapacityLimiter(n) for lane, n in VALIDATIONS_AT_ONCE.items()}

    async def _checked(request: Request, fn, *args):
        """Problem validation off the event loop, a few at a time: a flood of large bodies
        queues in its lane, while small submissions, /healthz, status and results answer as
        usual."""
        length = request.headers.get("content-length", "")
        small = length.isdigit() and int(length) <= LARGE_BODY_BYTES
        return await anyio.to_thread.run_sync(fn, *args,
                                              limiter=lanes["small" if small else "large"])

    def _validate(raw):
        body = _model(ValidateRequest, raw)
        problem, warnings = jobspec.check_problem(jobspec.problem_text(body.problem))
        return {"valid": True, "name": problem.name, "dofs": problem.system.n,
                "warnings": warnings}

    def _submit(raw, key: str | None):
        body = _model(JobRequest, raw)
        text = jobspec.problem_text(body.problem)
        problem, _ = jobspec.check_problem(text)
        jobspec.check_command(problem, body.command)
        inputs = {}
        if body.design is not None:
            inputs[jobspec.DESIGN_NAME] = jobspec.problem_text(body.design)
            jobspec.check_problem(inputs[jobspec.DESIGN_NAME], jobspec.DESIGN_NAME)
        if body.measured is not None:
            inputs[jobspec.MEASURED_NAME] = jobspec.problem_text(body.measured)
            jobspec.check_measured(inputs[jobspec.MEASURED_NAME], problem)
        argv = jobspec.options_argv(body.command, body.options, body.design is not None,
                                    problem, body.measured is not None)
        limit = min(body.time_limit_s or settings.time_limit_s, settings.time_limit_s)
        digest = hashlib.sha256(json.dumps(raw, sort_keys=True).encode()).hexdigest()
        try:
            job, created = store.submit(command=body.command, problem=text, options=argv,
                                        inputs=inputs, time_limit_s=limit,
                                        queue_limit=settings.queue_limit, idem_key=key,
                                        body_hash=digest)
        except QueueFull as exc:
            return JSONResponse({"detail": str(exc)}, 429,
                                headers={"Retry-After": str(exc.retry_after_s)})
        except IdempotencyConflict:
            raise HTTPException(409, f"Idempotency-Key {key!r} was used with another request "
                                "body; use a new key for a new job") from None
        return JSONResponse(job_view(job, store), 202 if created else 200,
                            headers={"Location": f"/v1/jobs/{job.id}"})

    @v1.get("/jobs", tags=["jobs"])
    def list_jobs(status: str | None = Query(None, description="|".join(STATUSES)),
                  limit: int = Query(50, ge=1, le=500),
                  cursor: str | None = Query(None, description="next_cursor of the last page")):
        """Jobs, newest first, `limit` a page; pass `next_cursor` back for the next page."""
        if status is not None and status not in STATUSES:
            raise HTTPException(422, f"status: {status!r}: expected one of "
                                f"{', '.join(STATUSES)}")
        before = None
        if cursor is not None:
            if not cursor.isdigit() or len(cursor) > 18:
                raise HTTPException(422, f"cursor: {cursor[:40]!r}: expected the next_cursor "
                                    "of a previous page")
            before = int(cursor)
        jobs = store.list(status, limit, before)
        nxt = str(jobs[-1].seq) if len(jobs) == limit else None
        return {"jobs": [job_view(j, store) for j in jobs], "next_cursor": nxt}

    watch = FinishWatch(store)

    @v1.get("/jobs/{job_id}", tags=["jobs"], responses=NO_JOB)
    async def status(job_id: str, wait: float = Query(0, ge=0, le=60, description=
                     "answer as soon as the job has finished, or after this many seconds")):
        """Status, progress, timestamps; on failure the command's message and exit code."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + wait
        job = await run_in_threadpool(_job, store, job_id)
        while job.status not in FINAL and (left := deadline - loop.time()) > 0:
            await watch.wait(job.id, left)
            job = await run_in_threadpool(_job, store, job_id)
        return job_view(job, store)

    @v1.get("/jobs/{job_id}/events", tags=["jobs"], responses=NO_JOB)
    def events(job_id: str):
        """The job's history: queued, claimed (per attempt), lease_expired, finished."""
        job = _job(store, job_id)
        return {"id": job.id, "events": [
            {"at": _iso(e["at"]), "event": e["event"], "worker": e["worker"],
             "attempt": e["attempt"], "detail": e["detail"]} for e in store.events(job.id)]}

    @v1.get("/jobs/{job_id}/result", tags=["jobs"], response_class=Response,
            responses={200: {"content": {"application/json": {}},
                             "description": "the command's --json payload"}}
            | _errors(_404="no such job, or a finished job without a result",
                      _409="the job has not finished"))
    def result(job_id: str):
        """Exactly the command's `--json` payload."""
        job = _job(store, job_id)
        payload = _payload_file(store, job)
        return Response(payload.read_bytes(), media_type="application/json")

    @v1.get("/jobs/{job_id}/files", tags=["jobs"], responses=NO_JOB)
    def files(job_id: str):
        """The job's output files (plots, design.yaml, report.md, CSVs)."""
        job = _job(store, job_id)
        return {"id": job.id, "files": [
            {"name": name, "size": path.stat().st_size,
             "url": f"/v1/jobs/{job.id}/files/{name}"}
            for name, path in output_files(store, job).items()]}

    @v1.get("/jobs/{job_id}/files/{name:path}", tags=["jobs"], response_class=Response,
            responses={200: {"content": {t: {} for t in sorted(set(_MEDIA.values()))},
                             "description": "the file"}}
            | _errors(_404="no such job, or not a file of the job"))
    def file(job_id: str, name: str):
        """One output file; only names that GET .../files lists are served."""
        job = _job(store, job_id)
        path = output_files(store, job).get(name)
        if path is None:
            raise HTTPException(404, f"file {name[:80]!r}: not a file of job {job.id}; "
                                f"GET /v1/jobs/{job.id}/files lists them")
        return Response(path.read_bytes(), media_type=_media_type(path),
                        headers={"Content-Disposition": f'inline; filename="{path.name}"'})

    @v1.delete("/jobs/{job_id}", tags=["jobs"],
               responses={202: {"description": "a running job: its worker stops it"},
                          204: {"description": "purged"}} | NO_JOB
               | _errors(_409="already finished (cancel), or not finished yet (purge)"))
    def cancel(job_id: str, purge: bool = Query(False, description=
               "delete the finished job: its record, events and files (204)")):
        """Cancel a queued job, or stop a running one (its worker stops it within a second);
        a finished job is left as it is (409). With `?purge=true`, delete a finished job
        instead (a queued or running one: 409, cancel it first)."""
        job = _job(store, job_id)
        if purge:
            if job.status not in FINAL or not store.purge(job.id):
                raise HTTPException(409, f"job {job.id} is {job.status}: only a finished job "
                                    "is deleted; cancel it first (DELETE without purge)")
            return Response(status_code=204)
        if job.status in FINAL:
            raise HTTPException(409, f"job {job.id} is already {job.status}")
        job = store.cancel(job.id)
        return JSONResponse(job_view(job, store), 200 if job.status == "cancelled" else 202)

    app.include_router(v1)
    page.install(app, store, settings, authorised)
    return app


# ------------------------------------------------------------------------------ views


def job_view(job: Job, store: Store) -> dict:
    base = f"/v1/jobs/{job.id}"
    links = {"self": base, "events": f"{base}/events", "page": f"/jobs/{job.id}"}
    if job.status in FINAL:
        links |= {"result": f"{base}/result", "files": f"{base}/files"}
    return {
        "id": job.id,
        "status": job.status,
        "command": job.command,
        "options": job.options,
        "created": _iso(job.created),
        "started": _iso(job.started),
        "finished": _iso(job.finished),
        "attempts": job.attempt,
        "worker": job.worker,
        "progress": job.progress,
        "cancel_requested": job.cancel_requested,
        "exit_code": job.exit_code,
        "message": job.message,
        "time_limit_s": job.time_limit_s,
        "links": links,
    }


def output_files(store: Store, job: Job) -> dict[str, Path]:
    """name → path of every file the command wrote (names relative to its results folder,
    e.g. 'solve/design.yaml'). Only these are ever served: no name from a request becomes a
    path, so nothing outside the job's folder can be reached."""
    out = store.run_dir(job.id) / "out"
    folders = [p for p in out.iterdir() if p.is_dir()] if out.is_dir() else []
    if len(folders) != 1:
        return {}
    root = folders[0]
    return {p.relative_to(root).as_posix(): p for p in sorted(root.rglob("*"))
            if p.is_file() and not p.is_symlink()}


def _payload_file(store: Store, job: Job) -> Path:
    if job.status not in FINAL:
        raise HTTPException(409, f"job {job.id} is {job.status}: the result is there once it "
                            "has finished")
    path = store.run_dir(job.id) / "stdout.json"
    if not path.is_file() or path.stat().st_size == 0:
        why = job.message or job.status
        raise HTTPException(404, f"job {job.id} has no result ({why})")
    return path


def _job(store: Store, job_id: str) -> Job:
    job = store.get(job_id)
    if job is None:
        raise HTTPException(404, f"job {job_id[:80]!r}: no such job")
    return job


def _iso(t: float | None) -> str | None:
    return None if t is None else datetime.fromtimestamp(t, timezone.utc).isoformat()


_MEDIA = {".png": "image/png", ".json": "application/json", ".csv": "text/csv",
          ".md": "text/markdown; charset=utf-8", ".yaml": "application/yaml",
          ".txt": "text/plain; charset=utf-8"}


def _media_type(path: Path) -> str:
    return _MEDIA.get(path.suffix, "application/octet-stream")


def _version() -> str:
    from mountopt.cli import _version

    return _version()


# --------------------------------------------------------------------- request bodies


def _body(model) -> dict:
    return {"requestBody": {"required": True, "content": {
        "application/json": {"schema": model.model_json_schema()}}}}


async def _json_body(request: Request, settings: Settings):
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if ctype != "application/json":
        raise RequestError(f"Content-Type {ctype or '(none)'!r}: expected application/json",
                           status=415)
    raw, limit = bytearray(), settings.max_request_bytes
    async for chunk in request.stream():
        raw += chunk
        if len(raw) > limit:
            raise RequestError(f"request body: larger than the limit of {limit} bytes",
                               status=413)
    return await run_in_threadpool(jobspec.parse_json_body, bytes(raw))  # off the event loop


def _model(model, raw):
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        raise jobspec.pydantic_errors(exc) from None


class _ContentLengthLimit:
    """413 before reading a body whose declared length is over the limit (a body without a
    length is counted as it is read, in _json_body)."""

    def __init__(self, app, limit: int):
        self.app, self.limit = app, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http":
            length = dict(scope["headers"]).get(b"content-length", b"0")
            if not length.isdigit() or int(length) > self.limit:
                detail = (f"request body: larger than the limit of {self.limit} bytes"
                          if length.isdigit() else "Content-Length: not a number")
                status = 413 if length.isdigit() else 400
                response = JSONResponse({"detail": detail}, status)
                return await response(scope, receive, send)
        return await self.app(scope, receive, send)


def _install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestError)
    async def request_error(_request, exc: RequestError):
        return JSONResponse({"detail": str(exc), "errors": exc.errors}, exc.status)

    @app.exception_handler(RequestValidationError)
    async def validation_error(_request, exc: RequestValidationError):
        errors = [{"path": ".".join(str(p) for p in e["loc"]), "message": e["msg"]}
                  for e in exc.errors()]
        first = errors[0] if errors else {"path": "", "message": "invalid request"}
        return JSONResponse({"detail": f"{first['path']}: {first['message']}",
                             "errors": errors}, 422)

    @app.exception_handler(Exception)
    async def internal_error(_request, exc: Exception):  # a bug: say so, without a traceback
        return JSONResponse({"detail": f"internal error: {type(exc).__name__}: {exc}"}, 500)
