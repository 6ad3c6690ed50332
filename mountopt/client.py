"""A client of `mountopt serve`.

    from mountopt.client import Client
    c = Client("http://127.0.0.1:8000", token=None)
    job = c.submit(Path("problems/paper_16dof.yaml"), "solve", {"max-iter": 200})
    job = c.wait(job["id"])               # polls with backoff until it has finished
    payload = c.result(job["id"])         # exactly what `mountopt solve FILE --json` prints
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

FINAL = ("succeeded", "failed", "cancelled")
LONG_POLL_S = 20.0


class ServiceError(RuntimeError):
    """A 4xx/5xx answer: its status and the server's one-line message."""

    def __init__(self, status: int, detail: str, errors: list | None = None,
                 retry_after: float | None = None):
        self.status, self.detail, self.errors, self.retry_after = status, detail, errors, \
            retry_after
        super().__init__(f"{status}: {detail}")


class Client:
    def __init__(self, url: str, token: str | None = None, timeout: float = 30.0):
        import httpx

        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.url = url.rstrip("/")
        self._http = httpx.Client(base_url=self.url, headers=headers, timeout=timeout)

    def close(self) -> None:
        self._http.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------- jobs

    def submit(self, problem: Path | str | dict, command: str = "modes",
               options: list[str] | dict | None = None, *, design: Path | str | dict | None = None,
               measured: Path | str | dict | None = None, time_limit_s: float | None = None,
               idempotency_key: str | None = None) -> dict:
        """Queue a job; `problem` is a file (Path), YAML text (str) or a dict; `design` (check,
        robust) and `measured` (calibrate) likewise. Returns the job (id, status, links)."""
        body: dict[str, Any] = {"problem": _problem(problem), "command": command,
                                "options": options or []}
        if design is not None:
            body["design"] = _problem(design)
        if measured is not None:
            body["measured"] = _problem(measured)
        if time_limit_s is not None:
            body["time_limit_s"] = time_limit_s
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else {}
        return self._json("POST", "/v1/jobs", json=body, headers=headers)

    def status(self, job_id: str) -> dict:
        return self._json("GET", f"/v1/jobs/{job_id}")

    def wait(self, job_id: str, timeout: float | None = None, first_s: float = 0.05,
             factor: float = 2.0, max_interval_s: float = 5.0) -> dict:
        """The job once it has finished (succeeded, failed or cancelled). Each request waits
        at the server for the finish (long polling, up to LONG_POLL_S); a request that fails
        (server restarting, 429, network) is retried after a pause that grows from first_s
        by `factor` up to max_interval_s. TimeoutError after `timeout` seconds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        pause = first_s
        while True:
            left = LONG_POLL_S if deadline is None else deadline - time.monotonic()
            try:
                job = self._json("GET", f"/v1/jobs/{job_id}",
                                 params={"wait": round(max(0.0, min(left, LONG_POLL_S)), 3)})
            except ServiceError as exc:
                if exc.status < 500 and exc.status != 429:
                    raise
                job = None
            except _transient():
                job = None
            if job is not None and job["status"] in FINAL:
                return job
            if deadline is not None and time.monotonic() >= deadline:
                status = job["status"] if job else "unreachable"
                raise TimeoutError(f"job {job_id} still {status} after {timeout:g} s")
            if job is None:  # back off before asking again
                time.sleep(pause)
                pause = min(max_interval_s, pause * factor)

    def result(self, job_id: str) -> dict:
        """The command's --json payload."""
        return self._json("GET", f"/v1/jobs/{job_id}/result")

    def result_text(self, job_id: str) -> str:
        """The payload as the command printed it, byte for byte."""
        return self._request("GET", f"/v1/jobs/{job_id}/result").text

    def files(self, job_id: str) -> list[dict]:
        return self._json("GET", f"/v1/jobs/{job_id}/files")["files"]

    def download(self, job_id: str, name: str) -> bytes:
        return self._request("GET", f"/v1/jobs/{job_id}/files/{name}").content

    def cancel(self, job_id: str) -> dict:
        return self._json("DELETE", f"/v1/jobs/{job_id}")

    def jobs(self, status: str | None = None, limit: int = 50, cursor: str | None = None
             ) -> dict:
        params = {k: v for k, v in (("status", status), ("limit", limit), ("cursor", cursor))
                  if v is not None}
        return self._json("GET", "/v1/jobs", params=params)

    def validate(self, problem: Path | str | dict) -> dict:
        return self._json("POST", "/v1/validate", json={"problem": _problem(problem)})

    # ------------------------------------------------------------------ plumbing

    def _json(self, method: str, path: str, **kw):
        return self._request(method, path, **kw).json()

    def _request(self, method: str, path: str, **kw):
        r = self._http.request(method, path, **kw)
        if r.status_code >= 400:
            try:
                data = r.json()
            except ValueError:
                data = {"detail": r.text[:200] or r.reason_phrase}
            retry = r.headers.get("retry-after")
            raise ServiceError(r.status_code, str(data.get("detail")), data.get("errors"),
                               float(retry) if retry and retry.isdigit() else None)
        return r


def _transient():
    import httpx

    return (httpx.TransportError,)


def _problem(problem: Path | str | dict) -> str | dict:
    if isinstance(problem, Path):
        from mountopt.model.catalogue import inline_catalogue_text

        # a catalogue file beside the problem does not travel: its parts go inline
        return inline_catalogue_text(problem.read_text(encoding="utf-8"), problem)
    return problem
