"""Long polling: `GET /v1/jobs/{id}?wait=S` answers as soon as the job has finished.

Workers are other processes, so the server learns of a finish from the store: one query of
the events table every POLL_S while anyone waits, however many wait.
"""

from __future__ import annotations

import asyncio
import contextlib

from mountopt.service.store import FINAL

POLL_S = 0.01
RECHECK_S = 0.5  # a waiter also looks itself, in case a wake-up raced its registration


class FinishWatch:
    def __init__(self, store):
        self.store = store
        self.waiters: dict[str, set[asyncio.Event]] = {}
        self._task: asyncio.Task | None = None
        self._mark: int | None = None

    async def wait(self, job_id: str, timeout: float) -> None:
        """Return when job_id may have finished, or after `timeout` seconds."""
        event = asyncio.Event()
        self.waiters.setdefault(job_id, set()).add(event)
        if self._task is None or self._task.done():
            self._task = asyncio.get_running_loop().create_task(self._watch())
        try:
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(event.wait(), min(timeout, RECHECK_S))
        finally:
            self.waiters[job_id].discard(event)
            if not self.waiters[job_id]:
                del self.waiters[job_id]

    async def _watch(self) -> None:
        if self._mark is None:
            self._mark = self.store.last_event()
        while self.waiters:
            for rowid, job_id in self.store.events_after(self._mark, FINAL):
                self._mark = max(self._mark, rowid)
                for event in self.waiters.get(job_id, ()):
                    event.set()
            await asyncio.sleep(POLL_S)
