"""The job store: one SQLite database in WAL mode, the one record of every job, with each
job's files in a folder beside it (DATA/jobs/<id>/).

A worker claims a job with a lease and renews it with a heartbeat. A lease that runs out (the
worker was killed) returns the job to the queue, so a killed worker costs a retry, never a
lost or doubled job: finishing succeeds only for the worker and attempt that hold the job, and
moves the attempt's folder into place in the same transaction that flips the row.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import sqlite3
import threading
import time
from dataclasses import dataclass
from pathlib import Path

DB_FILE = "jobs.sqlite3"
STATUSES = ("queued", "running", "succeeded", "failed", "cancelled")
FINAL = ("succeeded", "failed", "cancelled")
ID_HEX = 32  # 128 random bits

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    command TEXT NOT NULL,
    problem TEXT NOT NULL,
    options TEXT NOT NULL,
    inputs TEXT NOT NULL,
    time_limit_s REAL NOT NULL,
    status TEXT NOT NULL,
    created REAL NOT NULL,
    started REAL,
    finished REAL,
    worker TEXT,
    lease_until REAL,
    attempt INTEGER NOT NULL DEFAULT 0,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    exit_code INTEGER,
    message TEXT,
    progress TEXT,
    idem_key TEXT UNIQUE,
    body_hash TEXT
);
CREATE INDEX IF NOT EXISTS jobs_status ON jobs (status, seq);
CREATE TABLE IF NOT EXISTS events (
    job_id TEXT NOT NULL,
    at REAL NOT NULL,
    event TEXT NOT NULL,
    worker TEXT,
    attempt INTEGER,
    detail TEXT
);
CREATE INDEX IF NOT EXISTS events_job ON events (job_id);
CREATE TABLE IF NOT EXISTS counters (
    name TEXT PRIMARY KEY,
    value REAL NOT NULL
);
"""
# run-time buckets of finished jobs (seconds), for /metrics' histogram
DURATION_BUCKETS = (0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60, 120, 300, 900, 3600)


class QueueFull(Exception):
    def __init__(self, queued: int, retry_after_s: int):
        self.queued, self.retry_after_s = queued, retry_after_s
        super().__init__(f"the queue is full ({queued} jobs waiting); retry in "
                         f"{retry_after_s} s")


class IdempotencyConflict(Exception):
    pass


@dataclass(frozen=True)
class Job:
    id: str
    seq: int
    command: str
    problem: str
    options: list
    inputs: dict
    time_limit_s: float
    status: str
    created: float
    started: float | None
    finished: float | None
    worker: str | None
    lease_until: float | None
    attempt: int
    cancel_requested: bool
    exit_code: int | None
    message: str | None
    progress: dict | None

    @classmethod
    def from_row(cls, row: sqlite3.Row) -> Job:
        d = dict(row)
        for key in ("idem_key", "body_hash"):
            d.pop(key, None)
        d["options"] = json.loads(d["options"])
        d["inputs"] = json.loads(d["inputs"])
        d["progress"] = json.loads(d["progress"]) if d["progress"] else None
        d["cancel_requested"] = bool(d["cancel_requested"])
        return cls(**d)


def new_id() -> str:
    return secrets.token_hex(ID_HEX // 2)


def is_job_id(text: str) -> bool:
    return len(text) == ID_HEX and all(c in "0123456789abcdef" for c in text)


class Store:
    def __init__(self, data_dir: str | Path):
        self.data = Path(data_dir).resolve()
        self.jobs_dir = self.data / "jobs"
        self.jobs_dir.mkdir(parents=True, exist_ok=True)
        self.path = self.data / DB_FILE
        self._local = threading.local()
        with self._read() as db:
            db.executescript(_SCHEMA)

    # ---------------------------------------------------------------- connections

    def _connect(self) -> sqlite3.Connection:
        """This thread's connection (opened once: opening costs more than most queries)."""
        db = getattr(self._local, "db", None)
        if db is None or self._local.pid != os.getpid():  # none yet, or inherited by a fork
            db = sqlite3.connect(self.path, timeout=30, isolation_level=None)
            db.row_factory = sqlite3.Row
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=FULL")  # a committed job survives any crash
            db.execute("PRAGMA busy_timeout=30000")
            self._local.db, self._local.pid = db, os.getpid()
        return db

    @contextlib.contextmanager
    def _tx(self, immediate: bool = False):
        db = self._connect()
        db.execute("BEGIN IMMEDIATE" if immediate else "BEGIN")
        try:
            yield db
        except BaseException:
            db.execute("ROLLBACK")
            raise
        db.execute("COMMIT")

    @contextlib.contextmanager
    def _read(self):
        yield self._connect()

    def job_dir(self, job_id: str) -> Path:
        if not is_job_id(job_id):  # ids are made here: anything else never names a folder
            raise ValueError(f"not a job id: {job_id!r}")
        return self.jobs_dir / job_id

    def run_dir(self, job_id: str) -> Path:
        """The finished attempt's folder: input/, out/, stdout.json, stderr.txt."""
        return self.job_dir(job_id) / "run"

    # ---------------------------------------------------------------- API side

    def submit(self, *, command: str, problem: str, options: list, inputs: dict,
               time_limit_s: float, queue_limit: int, idem_key: str | None = None,
               body_hash: str | None = None) -> tuple[Job, bool]:
        """A new queued job, or (with an idempotency key seen before, same body) the job made
        then; returns (job, created)."""
        with self._tx(immediate=True) as db:
            if idem_key is not None:
                row = db.execute("SELECT * FROM jobs WHERE idem_key = ?", (idem_key,)).fetchone()
                if row is not None:
                    if row["body_hash"] != body_hash:
                        raise IdempotencyConflict(idem_key)
                    return Job.from_row(row), False
            queued = db.execute("SELECT COUNT(*) FROM jobs WHERE status = 'queued'").fetchone()[0]
            if queued >= queue_limit:
                raise QueueFull(queued, self._retry_after(db, queued))
            job_id, now = new_id(), time.time()
            db.execute(
                "INSERT INTO jobs (id, command, problem, options, inputs, time_limit_s, status,"
                " created, idem_key, body_hash) VALUES (?, ?, ?, ?, ?, ?, 'queued', ?, ?, ?)",
                (job_id, command, problem, json.dumps(options), json.dumps(inputs),
                 time_limit_s, now, idem_key, body_hash))
            _event(db, job_id, "queued")
            row = db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        self.job_dir(job_id).mkdir(exist_ok=True)
        return Job.from_row(row), True

    @staticmethod
    def _retry_after(db, queued: int) -> int:
        """Seconds until the queue has room, from the recent jobs' run times and the number of
        workers seen running jobs (at least 1 s, at most 10 min)."""
        rows = db.execute("SELECT finished - started FROM jobs WHERE status = 'succeeded' "
                          "ORDER BY finished DESC LIMIT 20").fetchall()
        mean = sum(r[0] for r in rows) / len(rows) if rows else 5.0
        workers = db.execute("SELECT COUNT(DISTINCT worker) FROM jobs WHERE status = "
                             "'running'").fetchone()[0] or 1
        return int(min(600, max(1, round(mean * max(1, queued // 10) / workers))))

    def get(self, job_id: str) -> Job | None:
        if not is_job_id(job_id):
            return None
        with self._read() as db:
            row = db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return Job.from_row(row) if row else None

    def list(self, status: str | None = None, limit: int = 50, before: int | None = None
             ) -> list[Job]:
        """Newest first; `before` is the seq of the last job of the previous page."""
        sql, args = "SELECT * FROM jobs WHERE 1=1", []
        if status:
            sql += " AND status = ?"
            args.append(status)
        if before is not None:
            sql += " AND seq < ?"
            args.append(before)
        sql += " ORDER BY seq DESC LIMIT ?"
        args.append(limit)
        with self._read() as db:
            return [Job.from_row(r) for r in db.execute(sql, args).fetchall()]

    def events(self, job_id: str) -> list[dict]:
        with self._read() as db:
            rows = db.execute("SELECT * FROM events WHERE job_id = ? ORDER BY rowid",
                              (job_id,)).fetchall()
        return [dict(r) for r in rows]

    def last_event(self) -> int:
        with self._read() as db:
            return db.execute("SELECT COALESCE(MAX(rowid), 0) FROM events").fetchone()[0]

    def events_after(self, rowid: int, kinds: tuple[str, ...]) -> list[tuple[int, str]]:
        marks = ", ".join("?" * len(kinds))
        with self._read() as db:
            return db.execute(f"SELECT rowid, job_id FROM events WHERE rowid > ? AND event IN "
                              f"({marks}) ORDER BY rowid", (rowid, *kinds)).fetchall()

    def cancel(self, job_id: str) -> Job | None:
        """Cancel a queued job now; flag a running one (its worker stops it at its next
        heartbeat). A finished job is left as it is."""
        with self._tx(immediate=True) as db:
            row = db.execute("SELECT status FROM jobs WHERE id = ?", (job_id,)).fetchone()
            if row is None:
                return None
            if row["status"] == "queued":
                db.execute("UPDATE jobs SET status = 'cancelled', finished = ? WHERE id = ?",
                           (time.time(), job_id))
                _event(db, job_id, "cancelled")
            elif row["status"] == "running":
                db.execute("UPDATE jobs SET cancel_requested = 1 WHERE id = ?", (job_id,))
                _event(db, job_id, "cancel_requested")
        return self.get(job_id)

    def counts(self) -> dict[str, int]:
        with self._read() as db:
            rows = db.execute("SELECT status, COUNT(*) FROM jobs GROUP BY status").fetchall()
        return {s: 0 for s in STATUSES} | {r[0]: r[1] for r in rows}

    def counters(self) -> dict[str, float]:
        with self._read() as db:
            return dict(db.execute("SELECT name, value FROM counters").fetchall())

    def oldest_queued_age(self) -> float:
        with self._read() as db:
            row = db.execute("SELECT MIN(created) FROM jobs WHERE status = 'queued'").fetchone()
        return 0.0 if row[0] is None else max(0.0, time.time() - row[0])

    # ---------------------------------------------------------------- retention

    def purge(self, job_id: str) -> bool:
        """Delete a finished job: its row, its events and its folder. False if it is not
        there or not finished (a queued or running job is cancelled first)."""
        with self._tx(immediate=True) as db:
            cur = db.execute(f"DELETE FROM jobs WHERE id = ? AND status IN {FINAL}", (job_id,))
            if not cur.rowcount:
                return False
            db.execute("DELETE FROM events WHERE job_id = ?", (job_id,))
            _count(db, "jobs_deleted")
        shutil.rmtree(self.job_dir(job_id), ignore_errors=True)
        return True

    def prune(self, keep_days: float | None = None, max_jobs: int | None = None) -> int:
        """Retention: delete finished jobs that finished more than keep_days ago, and the
        oldest finished ones past the newest max_jobs finished. Queued and running jobs are
        never deleted. Returns how many were."""
        ids: set[str] = set()
        with self._read() as db:
            if keep_days is not None:
                cutoff = time.time() - keep_days * 86400
                ids |= {r[0] for r in db.execute(
                    f"SELECT id FROM jobs WHERE status IN {FINAL} AND finished < ?",
                    (cutoff,)).fetchall()}
            if max_jobs is not None:
                ids |= {r[0] for r in db.execute(
                    f"SELECT id FROM jobs WHERE status IN {FINAL} ORDER BY seq DESC "
                    "LIMIT -1 OFFSET ?", (max_jobs,)).fetchall()}
        return sum(self.purge(job_id) for job_id in sorted(ids))

    # ---------------------------------------------------------------- worker side

    def claim(self, worker: str, lease_s: float, max_attempts: int) -> Job | None:
        """The oldest queued job (or one whose worker's lease ran out), now running for
        `worker` under a fresh lease."""
        now = time.time()
        with self._tx(immediate=True) as db:
            self._expire(db, now, max_attempts)
            row = db.execute(
                "SELECT id, status FROM jobs WHERE status = 'queued' OR (status = 'running' "
                "AND lease_until < ?) ORDER BY seq LIMIT 1", (now,)).fetchone()
            if row is None:
                return None
            if row["status"] == "running":
                _event(db, row["id"], "lease_expired")
            db.execute("UPDATE jobs SET status = 'running', worker = ?, lease_until = ?, "
                       "attempt = attempt + 1, started = ?, progress = NULL WHERE id = ?",
                       (worker, now + lease_s, now, row["id"]))
            job = Job.from_row(db.execute("SELECT * FROM jobs WHERE id = ?",
                                          (row["id"],)).fetchone())
            _event(db, job.id, "claimed", worker, job.attempt)
        return job

    @staticmethod
    def _expire(db, now: float, max_attempts: int) -> None:
        """Jobs whose lease ran out and that must not run again: cancelled ones, and those
        that have lost a worker max_attempts times."""
        for row in db.execute("SELECT id, attempt, cancel_requested FROM jobs WHERE status = "
                              "'running' AND lease_until < ?", (now,)).fetchall():
            if row["cancel_requested"]:
                status, msg = "cancelled", None
            elif row["attempt"] >= max_attempts:
                status = "failed"
                msg = (f"error: the job's worker was lost {row['attempt']} times (killed, or "
                       "out of memory); the job is not retried")
            else:
                continue
            db.execute("UPDATE jobs SET status = ?, message = ?, finished = ? WHERE id = ?",
                       (status, msg, now, row["id"]))
            _event(db, row["id"], status, detail=msg)

    def cancel_requested(self, job_id: str) -> bool:
        with self._read() as db:
            row = db.execute("SELECT cancel_requested FROM jobs WHERE id = ?",
                             (job_id,)).fetchone()
        return bool(row and row[0])

    def heartbeat(self, job_id: str, worker: str, attempt: int, lease_s: float,
                  progress: dict | None) -> tuple[bool, bool]:
        """Renew the lease; returns (still ours, cancel requested)."""
        with self._tx(immediate=True) as db:
            cur = db.execute(
                "UPDATE jobs SET lease_until = ?, progress = COALESCE(?, progress) WHERE id = ? "
                "AND worker = ? AND attempt = ? AND status = 'running' RETURNING "
                "cancel_requested", (time.time() + lease_s,
                                     json.dumps(progress) if progress else None,
                                     job_id, worker, attempt))
            row = cur.fetchone()
        return (row is not None, bool(row and row[0]))

    def finish(self, job_id: str, worker: str, attempt: int, status: str, exit_code: int | None,
               message: str | None, attempt_dir: Path | None) -> bool:
        """Record the outcome, if this worker's attempt still holds the job: the attempt's
        folder becomes the job's run folder and the row flips, in one transaction. False (and
        nothing changed) when the job was taken over or cancelled meanwhile."""
        assert status in FINAL
        with self._tx(immediate=True) as db:
            row = db.execute("SELECT 1 FROM jobs WHERE id = ? AND worker = ? AND attempt = ? "
                             "AND status = 'running'", (job_id, worker, attempt)).fetchone()
            if row is None:
                return False
            if attempt_dir is not None and attempt_dir.exists():
                run = self.run_dir(job_id)
                if run.exists():  # a crash between this move and the commit, last time
                    shutil.rmtree(run)
                os.replace(attempt_dir, run)
            now = time.time()
            db.execute("UPDATE jobs SET status = ?, exit_code = ?, message = ?, finished = ?, "
                       "lease_until = NULL WHERE id = ?",
                       (status, exit_code, message, now, job_id))
            started = db.execute("SELECT started FROM jobs WHERE id = ?", (job_id,)).fetchone()
            if started[0] is not None:
                _count_duration(db, max(0.0, now - started[0]))
            _event(db, job_id, status, worker, attempt, message)
        return True

    def release(self, job_id: str, worker: str, attempt: int, count_attempt: bool = False
                ) -> None:
        """Give a job back to the queue: a worker shutting down cleanly (the attempt does not
        count against max_attempts), or a job whose process died (count_attempt: it does)."""
        undo = 0 if count_attempt else 1
        with self._tx(immediate=True) as db:
            cur = db.execute("UPDATE jobs SET status = 'queued', worker = NULL, lease_until = "
                             "NULL, attempt = attempt - ? WHERE id = ? AND worker = ? AND "
                             "attempt = ? AND status = 'running' AND cancel_requested = 0",
                             (undo, job_id, worker, attempt))
            if cur.rowcount:
                _event(db, job_id, "requeued" if count_attempt else "released", worker, attempt)


def _event(db, job_id: str, event: str, worker: str | None = None, attempt: int | None = None,
           detail: str | None = None) -> None:
    db.execute("INSERT INTO events VALUES (?, ?, ?, ?, ?, ?)",
               (job_id, time.time(), event, worker, attempt, detail))
    if event in FINAL or event in ("lease_expired", "requeued"):
        _count(db, f"events_{event}")


def _count(db, name: str, by: float = 1.0) -> None:
    """Counters that outlive the jobs they count (retention deletes jobs, /metrics' totals
    must never go down): kept in the same transaction as the change they count."""
    db.execute("INSERT INTO counters VALUES (?, ?) ON CONFLICT (name) DO UPDATE SET value = "
               "value + excluded.value", (name, by))


def _count_duration(db, seconds: float) -> None:
    _count(db, "duration_count")
    _count(db, "duration_sum", seconds)
    for le in DURATION_BUCKETS:
        if seconds <= le:
            _count(db, f"duration_le_{le:g}")
