"""Worker pools: the server process never touches GL or VTK (the jobs are in lecture.jobs).

Each worker is a process of its own (a one-process executor), so a worker that dies breaks only
itself. Every pool keeps a warm spare, started and initialised (EGL context made, programs
compiled) ahead of need: a worker that dies (SIGKILL, a crash) or hangs (SIGSTOP, a stuck driver:
its job passes the pool's deadline) is killed, the spare takes its place at once, the job is
retried there, and a new spare starts in the background. Frames flow again within one job's time
instead of a process start (about a second).
"""
from __future__ import annotations

import asyncio
import multiprocessing as mp
import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from . import jobs
from .jobs import job_frame, job_lobe, job_pid, job_plot, job_probe  # noqa: F401 - the jobs, by their old names

_init_render_worker = jobs.init_render_worker
_init_lobe_worker = jobs.init_lobe_worker


class WorkerFailed(RuntimeError):
    pass


class Worker:
    """One process, started now (with SIGINT and SIGTERM blocked, which it inherits: a Ctrl-C
    while it still starts must not interrupt it; it ignores both once running)."""

    def __init__(self, initializer):
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        try:
            self.executor = ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=initializer)
            self._pid = self.executor.submit(job_pid)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        self.started = time.monotonic()

    def pid(self, timeout: float | None = None) -> int:
        return self._pid.result(timeout)

    def ready(self) -> bool:
        return self._pid.done() and self._pid.exception() is None

    def kill(self):
        procs = list((getattr(self.executor, "_processes", None) or {}).values())
        self.executor.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            try:
                p.kill()
            except (OSError, AttributeError):
                pass
        if self._pid.done() and self._pid.exception() is None:
            try:
                os.kill(self._pid.result(), signal.SIGKILL)
            except OSError:
                pass


class Pool:
    """``workers`` processes running jobs, ``spares`` more kept warm; a job past ``deadline``
    seconds counts its worker as hung."""

    def __init__(self, name: str, workers: int, initializer, spares: int = 1, deadline: float | None = None):
        self.name, self.workers, self.initializer = name, workers, initializer
        self.spares_wanted, self.deadline = spares, deadline
        self.active: list[Worker] = []
        self.spares: list[Worker] = []
        self._idle: list[Worker] = []
        self._waiters: list[asyncio.Future] = []
        self._lock = threading.Lock()
        self.restarts = 0  # workers replaced (died or hung)
        self.hung = 0      # of them: past the deadline
        self.busy = 0      # jobs running now
        self._closed = False
        self._starting = 0

    # -- processes ---------------------------------------------------------------------------------
    def _ensure(self):
        with self._lock:
            if self._closed:
                raise WorkerFailed(f"the {self.name} pool is shut down")
            while len(self.active) < self.workers:
                w = self.spares.pop(0) if self.spares else Worker(self.initializer)
                self.active.append(w)
                self._idle.append(w)
        self._top_up_spares()

    def _top_up_spares(self):
        with self._lock:
            need = self.spares_wanted - len(self.spares) - self._starting
            if self._closed or need <= 0:
                return
            self._starting += need
        fresh = [Worker(self.initializer) for _ in range(need)]
        with self._lock:
            self._starting -= need
            if self._closed:
                for w in fresh:
                    w.kill()
            else:
                self.spares.extend(fresh)

    def _replace(self, w: Worker, reason: str):
        with self._lock:
            if w not in self.active:
                return
            self.active.remove(w)
            if w in self._idle:
                self._idle.remove(w)
            self.restarts += 1
        w.kill()
        from .metrics import event
        event("worker_replaced", level=30, pool=self.name, pid=w._pid.result() if w.ready() else None,
              reason=reason, spare_ready=any(s.ready() for s in self.spares))
        self._ensure_async()

    def _ensure_async(self):
        """A spare takes the dead worker's place now; its own replacement starts in a thread."""
        with self._lock:
            while len(self.active) < self.workers and self.spares:
                s = self.spares.pop(0)
                self.active.append(s)
                self._idle.append(s)
            missing = len(self.active) < self.workers
        if missing:
            self._ensure()
        threading.Thread(target=self._top_up_spares, daemon=True, name=f"{self.name}-spare").start()
        self._wake()

    def _wake(self):
        while self._waiters and self._idle:
            f = self._waiters.pop(0)
            if not f.done():
                f.set_result(None)
                break

    async def _acquire(self, newest: bool = False) -> Worker:
        self._ensure()
        while not self._idle:
            f = asyncio.get_running_loop().create_future()
            self._waiters.append(f)
            try:
                await f
            except asyncio.CancelledError:
                if f in self._waiters:
                    self._waiters.remove(f)
                self._wake()
                raise
        if newest:  # a retry goes to the freshest worker (the spare just promoted), not another suspect
            w = max(self._idle, key=lambda w: w.started)
            self._idle.remove(w)
            return w
        return self._idle.pop(0)

    def _release(self, w: Worker):
        if w in self.active and w not in self._idle:
            self._idle.append(w)
        self._wake()

    # -- jobs --------------------------------------------------------------------------------------
    async def run(self, fn, *args, deadline: float | None = None):
        """Run ``fn(*args)`` in a worker; a worker that dies or passes the deadline is replaced
        and the job retried once, on the spare."""
        deadline = deadline or self.deadline
        for attempt in (0, 1):
            w = await self._acquire(newest=attempt > 0)
            self.busy += 1
            try:
                fut = asyncio.wrap_future(w.executor.submit(fn, *args))
                if deadline and w.ready():
                    return await asyncio.wait_for(fut, deadline)
                return await fut  # a worker still starting gets no deadline on its first job
            except asyncio.TimeoutError:
                self.hung += 1
                self._replace(w, f"no answer within {deadline:g} s (hung)")
                if attempt:
                    raise WorkerFailed(f"the {self.name} worker did not answer within {deadline:g} s")
            except BrokenProcessPool:
                self._replace(w, "died")
                if attempt:
                    raise WorkerFailed(f"the {self.name} worker died")
            except RuntimeError as e:  # submit to a pool shut down under us
                if "shutdown" not in str(e):
                    raise
                self._replace(w, "shut down")
                if attempt:
                    raise WorkerFailed(f"the {self.name} worker was shut down") from e
            finally:
                self.busy -= 1
                self._release(w)

    def warmed(self) -> bool:
        """Every worker and spare started and initialised."""
        ws = list(self.active) + list(self.spares)
        return len(ws) >= self.workers + self.spares_wanted and all(w.ready() for w in ws)

    def pids(self) -> list[int]:
        return [w.pid(120) for w in list(self.active)]

    def warm(self) -> list[int]:
        """Start the workers and spares now (a process start and its context take a second)
        rather than on the first request; returns the active workers' pids."""
        try:
            self._ensure()
            for w in list(self.spares):
                w.pid(120)
            return self.pids()
        except (BrokenProcessPool, WorkerFailed, RuntimeError):
            if self._closed:  # stopped while it started (Ctrl-C early): nothing to report
                return []
            raise

    def shutdown(self):
        with self._lock:
            self._closed = True
            everyone = self.active + self.spares
            self.active, self.spares, self._idle = [], [], []
        for w in everyone:
            w.kill()
        for w in everyone:  # join the executors' threads: their queues and semaphores are freed
            w.executor.shutdown(wait=True)
