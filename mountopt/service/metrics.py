"""`GET /metrics`: the service in the Prometheus text format (version 0.0.4).

Jobs by state and the queue come from the store as it is now; the totals (jobs finished by
outcome, requeues, lease expiries, deleted jobs, run times) from its counters table, kept in
the same transactions as the changes they count, so they never go down (retention deletes jobs,
not counts); worker restarts and HTTP answers are counted by this server process since it
started.
"""

from __future__ import annotations

from collections import Counter
from threading import Lock

from mountopt.service.store import DURATION_BUCKETS, FINAL, STATUSES, Store

CONTENT_TYPE = "text/plain; version=0.0.4; charset=utf-8"


class HttpCounts:
    """Answers by status code, counted by the request-log middleware."""

    def __init__(self):
        self._lock, self._counts = Lock(), Counter()

    def add(self, status: int) -> None:
        with self._lock:
            self._counts[status] += 1

    def snapshot(self) -> dict[int, int]:
        with self._lock:
            return dict(self._counts)


def render(store: Store, *, workers: int, worker_pids: list[int], worker_restarts: int,
           http: dict[int, int]) -> str:
    counts, counters = store.counts(), store.counters()
    out: list[str] = []

    def metric(name: str, kind: str, help_: str, samples: list[tuple[str, float]]) -> None:
        out.append(f"# HELP {name} {help_}")
        out.append(f"# TYPE {name} {kind}")
        out.extend(f"{name}{labels} {_num(value)}" for labels, value in samples)

    metric("mountopt_jobs", "gauge", "Jobs in the store by state.",
           [(f'{{state="{s}"}}', counts[s]) for s in STATUSES])
    metric("mountopt_queue_depth", "gauge", "Jobs waiting for a worker.",
           [("", counts["queued"])])
    metric("mountopt_queue_oldest_seconds", "gauge", "Age of the oldest queued job.",
           [("", store.oldest_queued_age())])
    metric("mountopt_jobs_finished_total", "counter", "Jobs finished, by outcome.",
           [(f'{{outcome="{s}"}}', counters.get(f"events_{s}", 0)) for s in FINAL])
    metric("mountopt_jobs_requeued_total", "counter",
           "Attempts given back to the queue because their process or worker was lost.",
           [("", counters.get("events_requeued", 0))])
    metric("mountopt_leases_expired_total", "counter",
           "Jobs taken over after their worker's lease ran out.",
           [("", counters.get("events_lease_expired", 0))])
    metric("mountopt_jobs_deleted_total", "counter",
           "Finished jobs deleted (retention or DELETE ...?purge=true).",
           [("", counters.get("jobs_deleted", 0))])
    buckets = [(f'{{le="{le:g}"}}', counters.get(f"duration_le_{le:g}", 0))
               for le in DURATION_BUCKETS]
    buckets.append(('{le="+Inf"}', counters.get("duration_count", 0)))
    out.append("# HELP mountopt_job_duration_seconds Run time of finished jobs (from claim to "
               "finish).")
    out.append("# TYPE mountopt_job_duration_seconds histogram")
    out.extend(f"mountopt_job_duration_seconds_bucket{labels} {_num(v)}" for labels, v in buckets)
    out.append(f"mountopt_job_duration_seconds_sum {_num(counters.get('duration_sum', 0))}")
    out.append(f"mountopt_job_duration_seconds_count {_num(counters.get('duration_count', 0))}")
    metric("mountopt_workers", "gauge", "Worker processes configured and alive.",
           [('{kind="configured"}', workers), ('{kind="alive"}', len(worker_pids))])
    metric("mountopt_worker_restarts_total", "counter",
           "Worker processes started again after one died, since the server started.",
           [("", worker_restarts)])
    metric("mountopt_http_responses_total", "counter",
           "HTTP answers by status code, since the server started.",
           [(f'{{code="{code}"}}', n) for code, n in sorted(http.items())])
    return "\n".join(out) + "\n"


def _num(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else repr(float(value))
