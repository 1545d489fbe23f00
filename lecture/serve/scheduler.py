"""The render scheduler: every render, probe, plot and lobe any page asks for goes through here.

- Per connection (a :class:`Client`: one page's socket, or one HTTP request) at most
  ``MAX_OUTSTANDING`` requests are queued or in flight, across all its demos and slots; within
  that, latest wins per slot (type, demo, slot or plot): a newer request replaces a queued older
  one. A request beyond the bound is refused with an error naming the bound.
- Workers are handed out round-robin across connections: one connection's queue never delays
  another's by more than one job, and while several connections are active none holds more
  than ``workers - 1`` workers at once (the others always find one free).
- Within a connection, frames come first: a plot waits while that page's frame is queued or
  renders (plots are numpy and cheap, but they share the two cores), unless it has waited
  ``PLOT_DEFER_S``; and a connection's plots run one at a time (with more than two workers, on all
  but one), so the page's next frame always finds a worker free.
- Identical requests (the same kind, validated parameters, size, quality, options) are rendered
  once: a request for a key already being rendered waits for that render, and every waiter is
  sent the same bytes. Results are kept in a byte-bounded LRU cache (:class:`ByteLRU`) that
  serves revisited states to anyone.
- Under load (more queued frames than ``BUSY_FACTOR`` per worker) drafts (frames sent while a
  slider moves) are rendered smaller, each page's plots are updated at most every
  ``PLOT_BUSY_S``, and every frame's header says ``busy: true``; the resting frame of the final
  state is never shrunk nor dropped, and the newest plot request is served once its turn comes.
"""
from __future__ import annotations

import asyncio
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Callable

MAX_OUTSTANDING = 8     # requests queued or in flight per connection, all demos and slots
PLOT_DEFER_S = 0.15     # a plot waits for its page's frames at most this long
BUSY_FACTOR = 2         # queued renders per worker above which the server counts as busy
BUSY_DRAFT_SCALE = 0.6  # while busy, a draft is rendered at this fraction of the size its page asked
ACTIVE_S = 2.0          # a connection that asked within this is active (for the fair share)
PLOT_BUSY_S = 0.5       # while busy, a page's plot of one kind is updated at most this often


def busy_draft_size(size: int) -> int:
    """The size a draft asked at ``size`` is rendered at while the server is busy: BUSY_DRAFT_SCALE of
    it, a multiple of 32, at least 128 (never larger than asked): 320 -> 192, 192 -> 128."""
    return min(size, max(128, int(size * BUSY_DRAFT_SCALE) // 32 * 32))


class ByteLRU:
    """An LRU map bounded by the bytes of its values (``size_of``), not by their count."""

    def __init__(self, max_bytes: int, size_of: Callable[[Any], int]):
        self.max_bytes, self.size_of = max_bytes, size_of
        self._d: OrderedDict = OrderedDict()
        self.bytes = 0
        self.hits = self.misses = self.evictions = 0

    def get(self, key):
        v = self._d.get(key)
        if v is None:
            self.misses += 1
            return None
        self._d.move_to_end(key)
        self.hits += 1
        return v[0]

    def put(self, key, value):
        n = self.size_of(value) + 200  # the key and the entry's own bookkeeping, roughly
        if n > self.max_bytes // 4:
            return  # too big to be worth keeping: it would push out many others
        old = self._d.pop(key, None)
        if old is not None:
            self.bytes -= old[1]
        self._d[key] = (value, n)
        self.bytes += n
        while self.bytes > self.max_bytes:
            _, (_, m) = self._d.popitem(last=False)
            self.bytes -= m
            self.evictions += 1

    def __len__(self):
        return len(self._d)


def result_bytes(value) -> int:
    """Bytes held by a job's result: frames (meta, bytes), lobes (bytes, picks), plot JSON text,
    probe dicts, texture sets."""
    if isinstance(value, (bytes, str)):
        return len(value)
    if isinstance(value, dict):
        return sum(result_bytes(v) for v in value.values()) + 64 * len(value)
    if isinstance(value, (tuple, list)):
        return sum(result_bytes(v) for v in value) + 16 * len(value)
    return 32


@dataclass
class Job:
    """One request: ``slot`` is its latest-wins place within its connection, ``key`` its identity
    for rendering once and caching (None: not shared), ``fn(*args)`` runs in ``pool``."""
    slot: tuple
    key: tuple | None
    pool: str
    fn: Callable
    args: tuple
    kind: str = "frame"         # frame | probe | plot | lobe | ... (frames and probes first)
    draft: bool = False
    info: dict = field(default_factory=dict)  # the connection's own fields for the reply (seq ...)
    t: float = field(default_factory=time.monotonic)
    shrink: Callable | None = None  # (job) -> a smaller job of the same request, used while busy
    retry: bool = True              # retried once on a spare if its worker dies or hangs (not a user's shader)


class Client:
    """A connection that asks for jobs; the scheduler calls :meth:`deliver` with each result
    (or exception). Subclasses (the socket's Session, an HTTP request) send it."""

    def __init__(self):
        self.pending: OrderedDict[tuple, Job] = OrderedDict()
        self.running: dict[str, int] = {}  # pool -> jobs of this client dispatched there
        self.waiting = 0                   # jobs attached to another's identical render
        self.frames_running = 0
        self.plots_running = 0
        self.last_started: dict[tuple, float] = {}  # slot -> when its last job started
        self.last_request = 0.0
        self.closed = False

    def outstanding(self) -> int:
        return len(self.pending) + sum(self.running.values()) + self.waiting

    def deliver(self, job: Job, result, error: BaseException | None, busy: bool):  # pragma: no cover
        raise NotImplementedError


class Refused(Exception):
    pass


class Scheduler:
    def __init__(self, pools: dict, cache_bytes: int = 64 << 20, metrics=None):
        self.pools = pools
        self.cache = ByteLRU(cache_bytes, result_bytes)
        self.clients: list[Client] = []
        self.rr = {name: 0 for name in pools}
        self.free = {name: p.workers for name, p in pools.items()}
        self.inflight: dict[tuple, list[tuple[Client, Job]]] = {}  # key -> waiters
        self.metrics = metrics
        self.rendered = 0   # jobs run in a worker
        self.shared = 0     # requests answered by another's render in flight
        self.tasks: set[asyncio.Task] = set()
        self._later: set[str] = set()
        self._busy = (0.0, False)  # (when, busy()): counted again after a request or a millisecond

    # -- connections -------------------------------------------------------------------------------
    def add(self, client: Client):
        self.clients.append(client)

    def remove(self, client: Client):
        client.closed = True
        client.pending.clear()
        if client in self.clients:
            self.clients.remove(client)

    # -- requests ----------------------------------------------------------------------------------
    def submit(self, client: Client, job: Job):
        """Queue ``job`` for ``client`` (latest wins per slot); raises Refused past the bound."""
        self._busy = (0.0, False)
        client.last_request = time.monotonic()
        if job.slot in client.pending:
            del client.pending[job.slot]  # latest wins: the older queued request is dropped
        elif client.outstanding() >= MAX_OUTSTANDING:
            raise Refused(f"too many requests at once: at most {MAX_OUTSTANDING} renders, plots and "
                          f"probes may be queued or in flight per connection; this one was dropped")
        if job.key is not None:
            hit = self.cache.get(job.key)
            if hit is not None:
                self._count("cache_hits")
                client.deliver(job, hit, None, False)
                return
        client.pending[job.slot] = job
        self._pump(job.pool)

    def backlog(self, pool: str = "render", kind: str | None = None) -> int:
        return sum(1 for c in self.clients for j in c.pending.values()
                   if j.pool == pool and (kind is None or j.kind == kind))

    def busy(self) -> bool:
        # asked for every job started and every frame delivered: the backlog is counted again after a
        # new request (submit) or, as jobs leave the queues, once a millisecond
        now = time.monotonic()
        if now - self._busy[0] > 0.001:
            self._busy = (now, self.backlog("render", "frame") > BUSY_FACTOR * self.pools["render"].workers)
        return self._busy[1]

    def _active(self) -> int:
        now = time.monotonic()
        return sum(1 for c in self.clients if now - c.last_request < ACTIVE_S)

    def _next_job(self, c: Client, pool: str, cap: int, now: float, busy: bool) -> Job | None:
        if c.running.get(pool, 0) >= cap:
            return None
        plot = None
        for job in c.pending.values():
            if job.pool != pool:
                continue
            if job.kind in ("frame", "probe"):
                return job
            if busy and job.kind == "plot" and now - c.last_started.get(job.slot, 0.0) < PLOT_BUSY_S:
                self._pump_later(pool, PLOT_BUSY_S)  # plots less often while busy
                continue
            if plot is None:
                plot = job
        if plot is not None and plot.kind == "plot" and c.frames_running and now - plot.t < PLOT_DEFER_S:
            return None  # this page's frame renders: its plots follow it (pumped again when it ends)
        if plot is not None and plot.kind == "plot" and c.plots_running >= max(1, self.pools[pool].workers - 1):
            return None  # its plots one after another: a worker stays free for its next frame
        return plot

    def _pump(self, pool: str):
        if pool not in self.pools:
            return
        now = time.monotonic()
        workers = self.pools[pool].workers
        cap = workers if self._active() <= 1 else max(1, workers - 1)
        busy = pool == "render" and self.busy()
        while self.free[pool] > 0 and self.clients:
            n = len(self.clients)
            start = self.rr[pool] % n
            for i in range(n):
                c = self.clients[(start + i) % n]
                job = self._next_job(c, pool, cap, now, busy)
                if job is not None:
                    self.rr[pool] = (start + i + 1) % n
                    del c.pending[job.slot]
                    c.last_started[job.slot] = now
                    self._start(c, job)
                    break
            else:
                return

    def _start(self, c: Client, job: Job):
        busy = False
        if job.draft and job.shrink is not None and self.busy():
            job, busy = job.shrink(job), True
        if job.key is not None:
            hit = self.cache.get(job.key)
            if hit is not None:
                self._count("cache_hits")
                c.deliver(job, hit, None, busy or self.busy())
                return
            if job.key in self.inflight:
                self.shared += 1
                self._count("shared")
                c.waiting += 1
                self.inflight[job.key].append((c, job))
                return
            self.inflight[job.key] = [(c, job)]
        self.free[job.pool] -= 1
        c.running[job.pool] = c.running.get(job.pool, 0) + 1
        if job.kind == "frame":
            c.frames_running += 1
        elif job.kind == "plot":
            c.plots_running += 1
        task = asyncio.get_running_loop().create_task(self._run(c, job, busy))
        self.tasks.add(task)
        task.add_done_callback(self.tasks.discard)

    async def _run(self, c: Client, job: Job, busy: bool):
        result, error = None, None
        t0 = time.perf_counter()
        try:
            pool = self.pools[job.pool]
            # a job that must not be retried says so; the others call the pool as it always was
            result = await (pool.run(job.fn, *job.args) if job.retry else pool.run(job.fn, *job.args, retry=False))
            self.rendered += 1
            if self.metrics is not None:
                self.metrics.observe_job(job.kind, (time.perf_counter() - t0) * 1e3)
            if job.key is not None:
                self.cache.put(job.key, result)
        except asyncio.CancelledError:
            error = RuntimeError("the server is shutting down")
            raise
        except Exception as e:  # noqa: BLE001 - a failed job is reported to every waiter
            error = e
        finally:
            self.free[job.pool] += 1
            c.running[job.pool] -= 1
            if job.kind == "frame":
                c.frames_running -= 1
            elif job.kind == "plot":
                c.plots_running -= 1
            waiters = self.inflight.pop(job.key, [(c, job)]) if job.key is not None else [(c, job)]
            busy = busy or self.busy()
            for w, wj in waiters:
                if w is not c or wj is not job:
                    w.waiting -= 1
                if not w.closed:
                    try:
                        w.deliver(wj, result, error, busy)
                    except Exception:  # noqa: BLE001 - one waiter's failure is not another's
                        pass
            for pool in self.pools:
                self._pump(pool)

    def _pump_later(self, pool: str, delay: float):
        if pool not in self._later:
            def run():
                self._later.discard(pool)
                self._pump(pool)
            self._later.add(pool)
            asyncio.get_running_loop().call_later(delay, run)

    def _count(self, name: str):
        if self.metrics is not None:
            self.metrics.count(name)

    def cancel_all(self):
        for t in list(self.tasks):
            t.cancel()


def params_key(P: dict) -> str:
    """A canonical text of validated parameters, for identity across connections."""
    return repr(sorted(P.items()))
