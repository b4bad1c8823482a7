"""Background planning jobs: a bounded set of solver processes and a FIFO queue.

At most ``workers`` solver processes exist; jobs beyond that wait in the queue. Workers are
started on demand and kept warm between jobs. A job that runs past its timeout, or is
cancelled, is ended by killing its worker (a fresh one takes its place when needed).
One monitor thread owns the workers; the API threads only queue, cancel and read.
A job that ends is marked ended whatever fails while saving it: an end that cannot be
written is kept here, shown by the API and written again on every turn of the monitor.
"""

from __future__ import annotations

import collections
import logging
import multiprocessing as mp
import threading
import time
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

from ..io import plan_from_dict, plan_to_dict
from ..solvers.base import Throttle
from ..validate import validate
from . import worker
from .store import CANCELLED, DONE, FAILED, QUEUED, RUNNING, Store

log = logging.getLogger("sprayplan")

_ctx = mp.get_context("spawn")  # no fork of a threaded server


@dataclass
class LiveJob:
    """A queued or running job as the runner sees it."""

    id: int
    payload: dict[str, Any]
    timeout: float
    status: str = QUEUED
    progress: dict[str, Any] | None = None
    started: float | None = None  # monotonic
    version: int = 0  # bumped on every change (server-sent events watch it)
    ended: threading.Event = field(default_factory=threading.Event)

    def touch(self) -> None:
        self.version += 1


@dataclass
class _Worker:
    proc: Any  # multiprocessing Process
    conn: Connection
    job: LiveJob | None = None


class Runner:
    """Runs jobs from ``store`` in at most ``workers`` processes."""

    def __init__(self, store: Store, workers: int, progress_interval: float = 1.0) -> None:
        if workers < 1:
            raise ValueError("workers must be >= 1")
        self.store = store
        self.max_workers = int(workers)
        self.progress_interval = progress_interval  # seconds between progress writes to the db
        self._lock = threading.RLock()
        self._queue: collections.deque[LiveJob] = collections.deque()
        self._live: dict[int, LiveJob] = {}
        self._workers: list[_Worker] = []
        self._cancel: set[int] = set()
        self._saved: dict[int, Throttle] = {}  # per job: when its progress is saved
        self._unsaved: dict[int, tuple[str, str | None]] = {}  # ended, not yet in the db
        self._wake_r, self._wake_w = _ctx.Pipe(duplex=False)
        self._stopping = False
        self._thread: threading.Thread | None = None

    # API side -------------------------------------------------------------------
    def submit(self, job_id: int, payload: dict[str, Any], timeout: float) -> LiveJob:
        job = LiveJob(job_id, payload, float(timeout))
        with self._lock:
            if self._stopping:
                raise RuntimeError("the server is shutting down")
            self._queue.append(job)
            self._live[job_id] = job
            if self._thread is None:
                self._thread = threading.Thread(target=self._loop, name="sprayplan-jobs",
                                                daemon=True)
                self._thread.start()
        self._wake()
        return job

    def live(self, job_id: int) -> LiveJob | None:
        with self._lock:
            return self._live.get(job_id)

    def queued(self) -> int:
        with self._lock:
            return len(self._queue)

    def position(self, job_id: int) -> int | None:
        """1 for the next queued job to start, 2 for the one after, ...; None if not queued."""
        with self._lock:
            for i, job in enumerate(self._queue):
                if job.id == job_id:
                    return i + 1
        return None

    def unsaved_end(self, job_id: int) -> tuple[str, str | None] | None:
        """(status, error) of a job that ended but whose end the database has not taken yet."""
        with self._lock:
            return self._unsaved.get(job_id)

    def unsaved(self) -> int:
        with self._lock:
            return len(self._unsaved)

    def running(self) -> int:
        with self._lock:
            return sum(1 for w in self._workers if w.job is not None)

    def processes(self) -> int:
        with self._lock:
            return sum(1 for w in self._workers if w.proc.is_alive())

    def cancel(self, job_id: int, wait_s: float = 10.0) -> bool:
        """Cancel a queued or running job; False if it is not active here."""
        with self._lock:
            job = self._live.get(job_id)
            if job is None:
                return False
            if job.status == QUEUED and job in self._queue:
                self._queue.remove(job)
                self._end(job, CANCELLED, "cancelled by the user")
                return True
            self._cancel.add(job_id)
        self._wake()
        job.ended.wait(wait_s)
        return True

    def shutdown(self) -> None:
        """Stop every worker; jobs still queued or running are marked failed."""
        with self._lock:
            self._stopping = True
            thread = self._thread
        self._wake()
        if thread is not None:
            thread.join(timeout=30)
        with self._lock:
            for w in self._workers:
                self._kill(w)
            self._workers.clear()
            for job in list(self._live.values()):
                self._end(job, FAILED, "interrupted: the server stopped before the job finished")
            self._queue.clear()

    # monitor thread --------------------------------------------------------------
    def _wake(self) -> None:
        try:
            self._wake_w.send_bytes(b"x")
        except OSError:
            pass

    def _loop(self) -> None:
        while True:
            with self._lock:
                if self._stopping:
                    return
                try:
                    self._dispatch()
                except Exception:  # never let the monitor die
                    log.exception("job dispatch error")
                watch: list[Any] = [self._wake_r]
                for w in self._workers:
                    watch += [w.conn, w.proc.sentinel]
            wait(watch, timeout=0.2)
            while self._wake_r.poll():
                self._wake_r.recv_bytes()
            with self._lock:
                if self._stopping:
                    return
                try:
                    self._check_timeouts_and_cancels()
                    self._drain()
                except Exception:  # never let the monitor die
                    log.exception("job monitor error")
                self._save_unsaved()

    def _dispatch(self) -> None:
        while self._queue:
            idle = next((w for w in self._workers if w.job is None and w.proc.is_alive()), None)
            if idle is None:
                if len(self._workers) >= self.max_workers:
                    return
                try:
                    idle = self._spawn()
                except Exception as e:
                    job = self._queue.popleft()
                    log.exception("cannot start a solver process")
                    self._end(job, FAILED, f"internal error: cannot start a solver process: {e}")
                    continue
            job = self._queue.popleft()
            for waiting in self._queue:  # one place nearer the front
                waiting.touch()
            try:
                idle.conn.send(("job", job.id, job.payload))
            except OSError:
                self._retire(idle)
                self._queue.appendleft(job)
                continue
            idle.job = job
            job.started = time.monotonic()
            try:
                self.store.job_started(job.id)
            except Exception:
                log.exception("cannot mark job %d started", job.id)
            job.status = RUNNING
            job.touch()

    def _spawn(self) -> _Worker:
        parent, child = _ctx.Pipe(duplex=True)
        proc = _ctx.Process(target=worker.main, args=(child,), name="sprayplan-solver", daemon=True)
        proc.start()
        child.close()
        w = _Worker(proc, parent)
        self._workers.append(w)
        return w

    def _kill(self, w: _Worker) -> None:
        if w.proc.is_alive():
            w.proc.kill()
        w.proc.join(timeout=5)
        w.conn.close()

    def _retire(self, w: _Worker) -> None:
        self._kill(w)
        if w in self._workers:
            self._workers.remove(w)

    def _check_timeouts_and_cancels(self) -> None:
        now = time.monotonic()
        for w in list(self._workers):
            job = w.job
            if job is None or job.started is None:
                continue
            if job.id in self._cancel:
                self._retire(w)
                self._end(job, CANCELLED, "cancelled by the user")
            elif now - job.started > job.timeout:
                self._retire(w)
                self._end(job, FAILED, f"timed out after {job.timeout:g} s (the job's hard limit)")

    def _drain(self) -> None:
        for w in list(self._workers):
            try:
                while w.conn.poll():
                    self._handle(w, w.conn.recv())
            except (EOFError, OSError):
                pass
            if not w.proc.is_alive():
                code = w.proc.exitcode
                if w.job is not None:
                    self._end(w.job, FAILED, f"the solver process died (exit code {code})")
                self._retire(w)

    def _handle(self, w: _Worker, msg: tuple[Any, ...]) -> None:
        kind, job_id = msg[0], msg[1]
        job = w.job
        if job is None or job.id != job_id:
            return
        if kind == "progress":
            job.progress = msg[2]
            job.touch()
            due = self._saved.setdefault(job_id, Throttle(self.progress_interval))
            if due(time.monotonic()):
                try:
                    self.store.job_progress(job_id, msg[2])
                except Exception:
                    log.exception("cannot save the progress of job %d", job_id)
        elif kind == "done":
            w.job = None
            if job.started is not None and time.monotonic() - job.started > job.timeout:
                self._end(job, FAILED, f"timed out after {job.timeout:g} s (the job's hard limit)")
            else:
                self._finish(job, msg[2])
        elif kind == "error":
            w.job = None
            err_kind, text = msg[2], msg[3]
            if err_kind == "internal":
                log.error("job %d failed: %s", job_id, text)
                text = "internal error: " + text.splitlines()[0]
            self._end(job, FAILED, text)

    def _finish(self, job: LiveJob, out: dict[str, Any]) -> None:
        """Check the plan with the independent validator before it is stored."""
        try:
            plan, reported = plan_from_dict(out["plan"])
            validate(plan, reported)
        except Exception as e:
            log.error("job %d returned an invalid plan: %s", job.id, e)
            self._end(job, FAILED, f"internal error: the solver returned an invalid plan: {e}")
            return
        try:
            if job.progress is not None:
                self.store.job_progress(job.id, job.progress)
            self.store.add_plan_for_job(job.id, plan_to_dict(plan, out["solver"]), out["solver"])
        except Exception as e:
            log.exception("cannot save the plan of job %d", job.id)
            self._end(job, FAILED, f"internal error: cannot save the plan: {type(e).__name__}: {e}")
            return
        self._end(job, DONE, None, store=False)

    def _end(self, job: LiveJob, status: str, error: str | None, store: bool = True) -> None:
        """Mark a job ended, here at once and in the database as soon as it takes it."""
        if job.ended.is_set():
            return
        if store:
            try:
                if job.progress is not None:
                    self.store.job_progress(job.id, job.progress)
            except Exception:
                log.exception("cannot save the progress of job %d", job.id)
            self._unsaved[job.id] = (status, error)
            self._save_unsaved()
        job.status = status
        job.touch()
        self._cancel.discard(job.id)
        self._saved.pop(job.id, None)
        self._live.pop(job.id, None)
        job.ended.set()

    def _save_unsaved(self) -> None:
        for job_id, (status, error) in list(self._unsaved.items()):
            try:
                self.store.job_finished(job_id, status, error=error)
            except Exception:
                log.exception("cannot save the end of job %d (will retry)", job_id)
            else:
                del self._unsaved[job_id]
