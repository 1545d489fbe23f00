"""The web app: the deck page, its assets (served locally, no CDN), the WebSocket that streams
demo frames, and HTTP endpoints for stills, exports, textures, plots and /metrics.

The server process does no GL: every render happens in a worker process (lecture.serve.workers runs
lecture.serve.jobs). Every request goes through one scheduler (lecture.serve.scheduler): a bounded number per
connection, latest wins per slot, round-robin across connections, identical requests rendered
once and sent to every waiter, a byte-bounded frame cache. A bad message gets an error naming
what is wrong on its own socket, and nothing else is disturbed.
"""
from __future__ import annotations

import asyncio
import logging
import os
from contextlib import asynccontextmanager
from urllib.parse import urlsplit

from fastapi import FastAPI, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse, Response

from lecture import __version__
from lecture.classroom.routes import mount
from lecture.classroom.state import MAX_HANDINS
from lecture.deck.slides import SLIDES_DIR, SlideError, load_deck
from lecture.model.params import ParamError
from lecture.serve import jobs, workers
from lecture.serve.assets import VENDOR, WEB, CachedStaticFiles, HeadAsGet, _vendor_dir, theme
from lecture.serve.metrics import Metrics, event, setup_logging
from lecture.serve.page import render_page
from lecture.serve.scheduler import Client, Job, Refused, Scheduler, params_key
from lecture.serve.session import (
    CHECK_SIZE,
    DRAFT_QUALITY,
    FRAME_QUALITY,
    HEAVY_DEADLINE_S,
    LIVE_DEADLINE_S,
    LOBE_DEADLINE_S,
    MAX_DIGITS,
    MAX_EXPORT,
    MAX_SIZE,
    MIN_SIZE,
    BadRequest,
    Session,
    _demo,
    _demos,
    _validated,
    _validated_brdf,
)


def _query_params(request: Request) -> dict:
    skip = {"size", "fmt", "term", "cos_weighted", "log", "azimuth", "elevation"}
    return {k: v for k, v in request.query_params.items() if k not in skip}


def create_app(render_workers: int | None = None, warm: bool = True, classroom=None, spares: int | None = None,
               allow_origins: list[str] | None = None, cache_mb: int | None = None) -> FastAPI:
    n = render_workers or int(os.environ.get("PBR_RENDER_WORKERS", "2"))
    spares = spares if spares is not None else int(os.environ.get("PBR_SPARES", "1"))
    render_pool = workers.Pool("render", n, jobs.init_render_worker, spares=spares, deadline=LIVE_DEADLINE_S)
    lobe_pool = workers.Pool("lobe", 1, jobs.init_lobe_worker, spares=spares, deadline=LOBE_DEADLINE_S)
    # exports, textures: one worker at a lower priority, started on first use, no spare
    heavy_pool = workers.Pool("heavy", 1, jobs.init_heavy_worker, spares=0, deadline=HEAVY_DEADLINE_S)
    texture_pool = workers.Pool("texture", 1, jobs.init_texture_worker, spares=0, deadline=HEAVY_DEADLINE_S)
    metrics = Metrics()
    cache_mb = cache_mb if cache_mb is not None else int(os.environ.get("PBR_CACHE_MB", "64"))
    scheduler = Scheduler({"render": render_pool, "lobe": lobe_pool, "heavy": heavy_pool, "texture": texture_pool},
                          cache_bytes=cache_mb << 20, metrics=metrics)
    origins = set(allow_origins if allow_origins is not None else
                  filter(None, os.environ.get("PBR_ALLOW_ORIGINS", "").split(",")))
    sessions: set = set()

    @asynccontextmanager
    async def lifespan(app):
        setup_logging()
        load_deck(SLIDES_DIR)  # a bad slide fails the start, naming its file and field
        if warm:
            loop = asyncio.get_running_loop()
            await loop.run_in_executor(None, render_pool.warm)
            # the lobe worker starts in the background; the deck is usable at once
            loop.run_in_executor(None, lobe_pool.warm).add_done_callback(_report_warm)
            # the slides' texture images (256 px, the default size) are made and cached now
            prefetch = loop.create_task(_http_job(scheduler, _texture_job(TEXTURE_SIZE)))
            prefetch.add_done_callback(_report_warm)
        event("started", render_workers=n, spares=spares, cache_mb=cache_mb, pid=os.getpid())
        yield
        if warm:
            prefetch.cancel()
        scheduler.cancel_all()
        for s in list(sessions):
            s.close()
        for pool in (render_pool, lobe_pool, heavy_pool, texture_pool):
            pool.shutdown()
        event("stopped", pid=os.getpid())

    app = FastAPI(title="PBR Lecture", version=__version__, lifespan=lifespan,
                  docs_url=None, redoc_url=None, openapi_url=None)
    app.add_middleware(HeadAsGet)
    app.state.render_pool, app.state.lobe_pool, app.state.heavy_pool = render_pool, lobe_pool, heavy_pool
    app.state.scheduler, app.state.metrics, app.state.sessions = scheduler, metrics, sessions
    app.mount("/static", CachedStaticFiles(directory=WEB, max_age=60), name="static")

    @app.get("/vendor/reveal.js/theme/black.css")
    async def theme_css():
        css, _ = theme()
        return Response(css, media_type="text/css", headers={"Cache-Control": "public, max-age=86400"})

    @app.get("/vendor/theme-fonts/{name}")
    async def theme_font(name: str):
        data = theme()[1].get(name)
        if data is None:
            raise HTTPException(404, f"no font {name!r}")
        return Response(data, media_type="font/" + name.rsplit(".", 1)[1],
                        headers={"Cache-Control": "public, max-age=31536000, immutable"})
    for pkg in VENDOR:
        d = _vendor_dir(pkg)
        if d.is_dir():
            app.mount(f"/vendor/{pkg}", CachedStaticFiles(directory=d), name=pkg)

    @app.get("/", response_class=HTMLResponse)
    async def index(request: Request):
        if not _vendor_dir("reveal.js").is_dir():
            return HTMLResponse("<h1>Front-end libraries missing</h1><p>Run <code>make serve</code> "
                                "(it runs <code>npm ci</code>).</p>", status_code=500)
        # the print view is asked for in the query (?print-pdf), as modes/print.js reads it
        return HTMLResponse(render_page("classroom" if classroom is not None else "server",
                                        print_view="print-pdf" in request.query_params))

    @app.get("/api/deck")
    async def deck():
        return [{"id": s.id, "title": s.title, "file": s.file,
                 "demo": s.demo.public() if s.demo else None} for s in load_deck(SLIDES_DIR)]

    @app.get("/favicon.ico")
    async def favicon():
        return Response(status_code=204)

    @app.get("/api/texture/{name}.png")
    async def texture(name: str, size: int = TEXTURE_SIZE):
        """The procedural brick wall's maps (albedo, roughness, metalness, normal, height): all
        five of a size made at once in the texture worker (numpy, nice 5), kept in the byte-bounded cache."""
        if name not in jobs.TEXTURES:
            raise HTTPException(404, f"unknown texture {name[:40]!r}: allowed {', '.join(jobs.TEXTURES)}")
        if not 16 <= size <= 1024:
            raise HTTPException(400, f"size={size} is not allowed: from 16 to 1024")
        maps = await _http_job(scheduler, _texture_job(size))
        return Response(maps[name], media_type="image/png")

    @app.get("/healthz")
    async def healthz():
        return {"ok": True, "version": __version__, "pid": os.getpid(), "render_restarts": render_pool.restarts,
                "lobe_restarts": lobe_pool.restarts, "clients": len(sessions),
                "warm": render_pool.warmed() and lobe_pool.warmed(),
                "workers": {p.name: [w.pid() for w in list(p.active) if w.ready()]
                            for p in (render_pool, lobe_pool, heavy_pool, texture_pool)}}

    @app.get("/metrics")
    async def metrics_route():
        return Response(metrics.render(scheduler, len(sessions)), media_type=Metrics.CONTENT_TYPE)

    async def _http_frame(view: str, request: Request, fmt: str, default_size: int, max_size: int):
        try:
            demo = _demo(view)
            size = _query_int(request, "size", default_size, MIN_SIZE, max_size)
            P = demo.validate(_query_params(request))
        except (BadRequest, ParamError, ValueError) as e:
            raise HTTPException(400, str(e))
        meta, data = await _http_job(scheduler, Job(("still",), ("frame", params_key(P), size, fmt, FRAME_QUALITY),
                                                    "render", jobs.job_frame, (P, size, fmt, FRAME_QUALITY)))
        return Response(data, media_type="image/jpeg" if fmt == "jpeg" else "image/png",
                        headers={"X-Scale-Max": str(meta["scale_max"] or ""), "Cache-Control": "no-store"})

    @app.get("/api/still/{view}.jpg")
    async def still(view: str, request: Request):
        """A still frame (the speaker view's previews use these instead of live streams)."""
        return await _http_frame(view, request, "jpeg", 384, MAX_SIZE)

    @app.get("/api/export/{view}.png")
    async def export(view: str, request: Request):
        """The demo as it is on screen, at high resolution, as PNG: the same supersampled render
        as `pbr-lecture figures` (lecture.export.figures.render_image), in the heavy worker (SCHED_IDLE:
        an export never delays a live frame)."""
        try:
            demo = _demo(view)
            size = _query_int(request, "size", 2048, MIN_SIZE, MAX_EXPORT)
            P = demo.validate(_query_params(request))
        except (BadRequest, ParamError, ValueError) as e:
            raise HTTPException(400, str(e))
        data = await _http_job(scheduler, Job(("export",), ("export", params_key(P), size), "heavy",
                                              jobs.job_export, (P, size), kind="export"))
        return Response(data, media_type="image/png", headers={"Cache-Control": "no-store"})

    @app.websocket("/ws")
    async def ws_endpoint(ws: WebSocket):
        origin = ws.headers.get("origin")
        if not _origin_allowed(origin, ws.headers.get("host"), origins):
            metrics.refused.labels("origin").inc()
            event("ws_refused", level=logging.WARNING, origin=origin[:100], reason="origin not allowed")
            await ws.close(code=1008, reason="origin not allowed")
            return
        await ws.accept()
        session = Session(ws, scheduler, metrics)
        sessions.add(session)
        try:
            while True:
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    break
                if message.get("text") is not None:
                    await session.on_message(message["text"])
                else:
                    session.error("binary messages are not accepted: send JSON text")
                await asyncio.sleep(0)  # one message, then the other sockets' turn (a flood never holds the loop)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            sessions.discard(session)
            session.close()

    if classroom is not None:  # `serve --classroom`: lecture.classroom.room's routes (state sync, QR)
        classroom.frame_source = RoomFrames(scheduler, classroom).request
        classroom.check_source = RoomChecks(scheduler, classroom).check
        mount(app, classroom, _demos, lambda: [s.id for s in load_deck(SLIDES_DIR)],
              origin_ok=lambda ws: _origin_allowed(ws.headers.get("origin"), ws.headers.get("host"), origins))
    return app




TEXTURE_SIZE = 256  # /api/texture/NAME.png's default size (the slides' images)


def _texture_job(size: int) -> Job:
    return Job(("textures",), ("textures", size), "texture", jobs.job_textures, (size,), kind="texture")


def _report_warm(fut):
    if not fut.cancelled() and fut.exception() is not None:
        event("warm_failed", level=logging.ERROR, error=repr(fut.exception()))


def _query_int(request: Request, key: str, default: int, lo: int, hi: int) -> int:
    raw = request.query_params.get(key)
    if raw is None:
        return default
    if len(raw) > MAX_DIGITS or not raw.lstrip("-").isdigit():
        raise BadRequest(f"{key}={raw[:20]!r} is not allowed: an integer from {lo} to {hi}")
    v = int(raw)
    if not lo <= v <= hi:
        raise BadRequest(f"{key}={v} is not allowed: from {lo} to {hi}")
    return v


def _origin_allowed(origin: str | None, host: str | None, allowed: set) -> bool:
    """No Origin (not a browser: tests, curl, the bench) or the page's own origin; others only
    when named with --allow-origin (a page a student visits must not drive their lecture)."""
    if origin is None:
        return True
    if origin in allowed or "*" in allowed:
        return True
    try:
        return bool(host) and urlsplit(origin).netloc.lower() == host.lower()
    except ValueError:
        return False


class HttpClient(Client):
    """One HTTP request as a connection of its own in the scheduler's round-robin."""

    def __init__(self):
        super().__init__()
        self.future = asyncio.get_running_loop().create_future()

    def deliver(self, job, result, error, busy):
        if not self.future.done():
            if error is not None:
                self.future.set_exception(error)
            else:
                self.future.set_result(result)


async def _http_job(scheduler: Scheduler, job: Job):
    c = HttpClient()
    scheduler.add(c)
    try:
        scheduler.submit(c, job)
        return await c.future
    except workers.WorkerFailed as e:
        raise HTTPException(503, str(e))
    finally:
        scheduler.remove(c)


class RoomFrames(Client):
    """The classroom's pushed frames (lecture.classroom.room.Room.push_frames): one request per
    (lecturer state, size), latest wins per size, through the same scheduler as every page's
    requests (an identical request in flight, e.g. the presenter's own, is rendered once); each
    result goes back to the room, which sends the same bytes to every follower of that size."""

    def __init__(self, scheduler: Scheduler, room):
        super().__init__()
        self.scheduler, self.room = scheduler, room
        scheduler.add(self)

    def request(self, view: str, params: dict, size: int, draft: bool, info: dict, brdf=None):
        """``brdf``: the hand-in the lecturer shows (a BrdfFile), drawn as f_r, never retried (one
        that hangs would take the spare worker too)."""
        try:
            if brdf is not None:
                P = _validated_brdf(_demo(view), brdf, params)
                pk = params_key(P) + "|brdf " + brdf.digest
            else:
                P, pk = _validated(_demo(view), view, params)
            quality = DRAFT_QUALITY if draft else FRAME_QUALITY
            self.scheduler.submit(self, Job(("push", info["for"]), ("frame", pk, size, "jpeg", quality), "render",
                                            jobs.job_frame, (P, size, "jpeg", quality, brdf), kind="frame",
                                            draft=draft, info=info, retry=brdf is None))
        except (BadRequest, ParamError, SlideError, Refused) as e:
            event("push_refused", level=30, view=view, reason=str(e)[:200])
            if brdf is not None and not isinstance(e, Refused):
                self.room.frame_failed(info, str(e))

    def deliver(self, job: Job, result, error, busy: bool):
        if error is None:
            meta, data = result
            self.room.frame_ready(job.info, meta, data, busy)
        elif job.info.get("handin") is not None:
            why = ("it did not finish a frame within the deadline and its worker was replaced"
                   if isinstance(error, workers.WorkerFailed) else f"{type(error).__name__}: {str(error)[:200]}")
            event("push_failed", level=30, handin=job.info["handin"], reason=why[:200])
            self.room.frame_failed(job.info, why)


class RoomChecks(Client):
    """The check of each hand-in against its exercise's term (lecture.lab.brdfcheck), as a page's
    check runs (a render worker, the frame deadline, never retried): a hand-in that does not compile
    or hangs is marked so and cannot be shown. At most MAX_AT_ONCE are queued or in flight; the
    others wait here, oldest first."""
    MAX_AT_ONCE = 2

    def __init__(self, scheduler: Scheduler, room):
        super().__init__()
        self.scheduler, self.room = scheduler, room
        self.queued: list = []
        self.checking = 0
        scheduler.add(self)

    def check(self, brdf, view: str, n: int):
        if len(self.queued) >= MAX_HANDINS:  # as many as the room keeps: the oldest waiting one goes
            self.room.handin_checked(self.queued.pop(0)[2], {"status": "unchecked",
                                                             "message": "not checked: too many hand-ins at once"})
        self.queued.append((brdf, view, n))
        self._next()

    def _next(self):
        while self.queued and self.checking < self.MAX_AT_ONCE:
            brdf, view, n = self.queued.pop(0)
            self.checking += 1  # before: a cached result is delivered within submit
            try:
                ex = _demo(view).exercise
                self.scheduler.submit(self, Job(
                    ("handin", n), ("brdf_check", brdf.digest, ex["term"], ex["tolerance"], CHECK_SIZE), "render",
                    jobs.job_brdf_check, (brdf, ex["term"], ex["tolerance"], CHECK_SIZE, FRAME_QUALITY),
                    kind="frame", info={"n": n}, retry=False))
            except (BadRequest, SlideError, Refused) as e:
                self.checking -= 1
                self.room.handin_checked(n, {"status": "unchecked", "message": str(e)[:300]})

    def deliver(self, job: Job, result, error, busy: bool):
        self.checking -= 1
        n = job.info["n"]
        if error is None:
            c = result[0]["check"]
            self.room.handin_checked(n, {"status": "passed" if c["passed"] else "failed", "verdict": c["verdict"]})
        elif isinstance(error, workers.WorkerFailed):
            self.room.handin_checked(n, {"status": "broken", "message": "it did not finish within the deadline "
                                         f"({LIVE_DEADLINE_S:g} s): a loop that never ends? Its worker was replaced"})
        else:
            msg = str(error).splitlines()[0] if str(error) else type(error).__name__
            self.room.handin_checked(n, {"status": "broken", "message": f"it does not compile: {msg[:300]}"})
        self._next()


