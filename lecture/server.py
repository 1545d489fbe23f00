"""The web app: the deck page, its assets (served locally, no CDN), the WebSocket that streams
demo frames, and HTTP endpoints for stills, exports, textures, plots and /metrics.

The server process does no GL: every render happens in a worker process (lecture.workers runs
lecture.jobs). Every request goes through one scheduler (lecture.scheduler): a bounded number per
connection, latest wins per slot, round-robin across connections, identical requests rendered
once and sent to every waiter, a byte-bounded frame cache. A bad message gets an error naming
what is wrong on its own socket, and nothing else is disturbed.
"""
from __future__ import annotations

import asyncio
import functools
import html
import json
import logging
import os
import re
import stat
import struct
import time
from collections import OrderedDict, deque
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles

from . import __version__
from .params import ParamError
from .slides import SLIDES_DIR, SlideError, load_deck
from . import figures, jobs, workers
from .metrics import Metrics, event, setup_logging
from .scheduler import BUSY_DRAFT_SIZE, Client, Job, Refused, Scheduler, params_key

ROOT = Path(__file__).resolve().parent.parent
WEB = Path(__file__).resolve().parent / "web"
NODE_MODULES = Path(os.environ.get("PBR_NODE_MODULES", ROOT / "node_modules"))
VENDORED = Path(__file__).resolve().parent / "vendor"  # in a wheel (make dist): <pkg>/ is that package's dist/


def _vendor_dir(pkg: str) -> Path:
    d = NODE_MODULES / pkg / "dist"
    return d if d.is_dir() or not (VENDORED / pkg).is_dir() else VENDORED / pkg
MAX_MESSAGE = 16 * 1024
MIN_SIZE, MAX_SIZE, MAX_EXPORT = 32, 1024, 4096
MESSAGE_TYPES = ("frame", "probe", "plot", "lobe", "ab", "ab_probe")  # ab: lecture.compare
FRAME_QUALITY, DRAFT_QUALITY = 90, 75  # JPEG quality of a frame at rest and while a slider moves


class BadRequest(ValueError):
    pass


_demos_of: list = [None, {}]


def _demos():
    deck = load_deck(SLIDES_DIR)  # the same tuple while no slide file changed: its dict is kept
    if _demos_of[0] is not deck:
        _demos_of[:] = [deck, {s.id: s.demo for s in deck if s.demo is not None}]
        _VALIDATED.clear()  # a slide changed: its declaration decides again
    return _demos_of[1]


def _demo(view) -> object:
    if not isinstance(view, str):
        raise BadRequest("view must be a string: the id of a demo slide")
    demos = _demos()
    if view not in demos:
        raise BadRequest(f"unknown view {view[:40]!r}: allowed {', '.join(demos)}")
    return demos[view]


def _int(msg, key, lo, hi, default=None):
    v = msg.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise BadRequest(f"{key}={v!r} is not allowed: an integer from {lo} to {hi}")
    return v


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
        return Response(data, media_type="font/" + name.rsplit(".", 1)[1], headers={"Cache-Control": "public, max-age=31536000, immutable"})
    for pkg in ("reveal.js", "katex", "uplot"):
        d = _vendor_dir(pkg)
        if d.is_dir():
            app.mount(f"/vendor/{pkg}", CachedStaticFiles(directory=d), name=pkg)

    @app.get("/", response_class=HTMLResponse)
    async def index():
        if not _vendor_dir("reveal.js").is_dir():
            return HTMLResponse("<h1>Front-end libraries missing</h1><p>Run <code>make serve</code> "
                                "(it runs <code>npm ci</code>).</p>", status_code=500)
        return HTMLResponse(render_page(classroom=classroom is not None))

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
        as `pbr-lecture figures` (lecture.figures.render_image), in the heavy worker (SCHED_IDLE:
        an export never delays a live frame)."""
        try:
            demo = _demo(view)
            size = _query_int(request, "size", 2048, MIN_SIZE, MAX_EXPORT)
            P = demo.validate(_query_params(request))
        except (BadRequest, ParamError, ValueError) as e:
            raise HTTPException(400, str(e))
        data = await _http_job(scheduler, Job(("export",), ("export", params_key(P), size), "heavy",
                                              figures.job_export, (P, size), kind="export"))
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

    if classroom is not None:  # `serve --classroom`: lecture.classroom's routes (state sync, QR)
        from .classroom import mount
        classroom.frame_source = RoomFrames(scheduler, classroom).request
        mount(app, classroom, _demos, lambda: [s.id for s in load_deck(SLIDES_DIR)],
              origin_ok=lambda ws: _origin_allowed(ws.headers.get("origin"), ws.headers.get("host"), origins))
    return app


LIVE_DEADLINE_S = 3.0    # a frame, probe or plot job past this: its render worker is hung
LOBE_DEADLINE_S = 10.0
HEAVY_DEADLINE_S = 300.0
MAX_DIGITS = 20          # a JSON number longer than this is refused before it is converted
MAX_DEPTH = 16           # JSON nesting
MAX_BUNDLED = 4  # 2D plot requests one frame request may carry
RATE, BURST = 400.0, 400.0  # messages per second per socket (token bucket); more are coalesced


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
    from urllib.parse import urlsplit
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
    """The classroom's pushed frames (lecture.classroom.Room.push_frames): one request per
    (lecturer state, size), latest wins per size, through the same scheduler as every page's
    requests (an identical request in flight, e.g. the presenter's own, is rendered once); each
    result goes back to the room, which sends the same bytes to every follower of that size."""

    def __init__(self, scheduler: Scheduler, room):
        super().__init__()
        self.scheduler, self.room = scheduler, room
        scheduler.add(self)

    def request(self, view: str, params: dict, size: int, draft: bool, info: dict):
        try:
            P, pk = _validated(_demo(view), view, params)
            quality = DRAFT_QUALITY if draft else FRAME_QUALITY
            self.scheduler.submit(self, Job(("push", info["for"]), ("frame", pk, size, "jpeg", quality), "render",
                                            jobs.job_frame, (P, size, "jpeg", quality), kind="frame", draft=draft,
                                            info=info))
        except (BadRequest, ParamError, SlideError, Refused) as e:
            from .metrics import event
            event("push_refused", level=30, view=view, reason=str(e)[:200])

    def deliver(self, job: Job, result, error, busy: bool):
        if error is None:
            meta, data = result
            self.room.frame_ready(job.info, meta, data, busy)


class HeadAsGet:
    """HEAD is answered wherever GET is: routed as GET, the body left out (the headers, with
    the body's length, stay)."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] != "HEAD":
            return await self.app(scope, receive, send)

        async def send_head(message):
            if message["type"] == "http.response.body":
                if not message.get("more_body", False):
                    await send({"type": "http.response.body", "body": b"", "more_body": False})
                return
            await send(message)
        await self.app({**scope, "method": "GET"}, receive, send_head)


@functools.lru_cache(maxsize=1)
def theme() -> tuple[str, dict[str, bytes]]:
    """reveal.js's black theme with its fonts as files: the npm build inlines four Source Sans Pro
    faces as base64 (575 kB of its 580), which the browser parses with the stylesheet on every
    page load, before any script runs; as files (named by their hash) they are fetched once and
    kept in the browser's cache."""
    import base64
    import hashlib
    css = (_vendor_dir("reveal.js") / "theme" / "black.css").read_text()
    fonts: dict[str, bytes] = {}

    def out(m):
        data = base64.b64decode(m.group(2))
        name = f"{hashlib.sha1(data).hexdigest()[:16]}.{m.group(1)}"
        fonts[name] = data
        return f"url(/vendor/theme-fonts/{name})"
    return re.sub(r"url\(data:font/(woff2?);base64,([A-Za-z0-9+/=]+)\)", out, css), fonts


def theme_preloads() -> str:
    """Preload links for the theme's upright and italic text face and its semibold headings: a slide
    needs them at its first layout, and a font found only then is fetched only then."""
    css, _ = theme()
    links = []
    for rule in re.findall(r"@font-face\{([^}]*)\}", css):
        url = re.search(r"url\((/vendor/theme-fonts/[\w]+\.(woff2?))\)", rule)
        weight, italic = re.search(r"font-weight:\s*(\d+)", rule), "italic" in rule
        if url and weight and (weight.group(1) == "400" or not italic):
            links.append(f'<link rel="preload" as="font" type="font/{url.group(2)}" href="{url.group(1)}" crossorigin>')
    return "\n".join(links)


class CachedStaticFiles(StaticFiles):
    """Front-end libraries are pinned by package-lock.json: the browser may keep them for a day.
    The page's own modules (``max_age=60``) are kept a minute: a reload or a new tab within it
    starts without asking for twenty files again, and an edited module is live a minute later.

    Files are answered from memory (read once, again when their size or mtime changes): Starlette's
    FileResponse streams each file through worker threads, four thread hops per file, and a first
    visit asks for some thirty at once while the same two cores parse the page."""

    MAX_FILE = 4 << 20  # larger files (none today) are streamed as before

    def __init__(self, *args, max_age: int = 86400, **kwargs):
        super().__init__(*args, **kwargs)
        self.max_age = max_age
        self._bytes: dict[str, tuple[tuple, bytes]] = {}

    async def get_response(self, path: str, scope) -> Response:
        if scope["method"] not in ("GET", "HEAD"):
            return await super().get_response(path, scope)
        try:
            full_path, st = self.lookup_path(path)  # a stat of a local file: no thread hop
        except (OSError, ValueError):
            raise HTTPException(status_code=404)
        if not (st and stat.S_ISREG(st.st_mode)):
            raise HTTPException(status_code=404)
        return self.file_response(full_path, st, scope)

    def file_response(self, full_path, stat_result, scope, status_code: int = 200) -> Response:
        response = super().file_response(full_path, stat_result, scope, status_code)
        response.headers["Cache-Control"] = f"public, max-age={self.max_age}"
        ranged = any(k == b"range" for k, _ in scope.get("headers", ()))
        if response.status_code == 304 or ranged or stat_result.st_size > self.MAX_FILE:
            return response  # as Starlette answers it (a range, from the file)
        key = (stat_result.st_mtime_ns, stat_result.st_size)
        cached = self._bytes.get(str(full_path))
        if cached is None or cached[0] != key:
            cached = self._bytes[str(full_path)] = (key, Path(full_path).read_bytes())
        headers = {k: v for k, v in response.headers.items() if k != "content-length"}
        return Response(cached[1], status_code=status_code, headers=headers)


class _TooLong(ValueError):
    pass


def _bounded_int(s: str):
    if len(s) > MAX_DIGITS:
        raise _TooLong(f"a number written with {len(s)} digits: at most {MAX_DIGITS} are allowed")
    return int(s)


def _bounded_float(s: str):
    if len(s) > 2 * MAX_DIGITS + 8:
        raise _TooLong(f"a number written with {len(s)} characters: at most {2 * MAX_DIGITS + 8} are allowed")
    return float(s)


def _depth(text: str) -> int:
    """The deepest nesting of [ and { outside strings."""
    depth = best = 0
    in_str = esc = False
    for ch in text:
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "[{":
            depth += 1
            best = max(best, depth)
        elif ch in "]}":
            depth -= 1
    return best


def parse_message(text: str) -> dict:
    """A WebSocket message as a dict, or BadRequest naming what is wrong: too large, not UTF-8
    (the bad byte and its offset), nested too deeply, a number too long to convert, not JSON."""
    if len(text) > MAX_MESSAGE:
        raise BadRequest(f"message of {len(text)} bytes is too large: at most {MAX_MESSAGE}")
    if not text.isascii():
        try:
            text.encode("utf-8")
        except UnicodeEncodeError as e:
            bad = text[e.start]
            byte = ord(bad) - 0xDC00 if 0xDC80 <= ord(bad) <= 0xDCFF else None
            offset = len(text[:e.start].encode("utf-8", "surrogateescape"))
            what = f"byte 0x{byte:02X}" if byte is not None else f"character U+{ord(bad):04X}"
            raise BadRequest(f"message is not valid UTF-8: {what} at byte {offset}; send JSON text in UTF-8")
    if text.count("[") + text.count("{") > MAX_DEPTH:
        d = _depth(text)
        if d > MAX_DEPTH:
            raise BadRequest(f"message is nested too deeply: {d} levels of arrays/objects, at most {MAX_DEPTH}")
    try:
        msg = json.loads(text, parse_int=_bounded_int, parse_float=_bounded_float)
    except _TooLong as e:
        raise BadRequest(f"message has {e}") from None
    except RecursionError:
        raise BadRequest(f"message is nested too deeply: at most {MAX_DEPTH} levels") from None
    except json.JSONDecodeError as e:
        raise BadRequest(f"message is not valid JSON: {e.msg} at character {e.pos}") from None
    except ValueError as e:  # e.g. a number Python refuses
        raise BadRequest(f"message is not valid JSON: {str(e)[:80]}") from None
    if not isinstance(msg, dict):
        raise BadRequest("message must be a JSON object {type, view, seq, params}")
    return msg


class Session(Client):
    """One page's socket: validation, then its requests to the scheduler (latest wins per slot,
    at most MAX_OUTSTANDING at once), its replies through its own sender (latest wins per slot:
    a slow page gets the newest reply when it can take it, never a backlog, and never holds up
    another page), and a rate limit on what it may send."""

    def __init__(self, ws: WebSocket, scheduler: Scheduler, metrics: Metrics | None = None):
        super().__init__()
        self.ws, self.scheduler, self.metrics = ws, scheduler, metrics
        self.outbox: OrderedDict[tuple, tuple[bool, object]] = OrderedDict()
        self.errors: deque = deque(maxlen=16)
        self.wake = asyncio.Event()
        self.tokens, self.t_tokens = BURST, time.monotonic()
        self.dropped, self.deferred, self.limit_told = 0, None, 0.0
        scheduler.add(self)
        self.sender = asyncio.get_running_loop().create_task(self._send_loop())

    # -- replies -----------------------------------------------------------------------------------
    def error(self, message: str, msg: dict | None = None):
        out = {"type": "error", "message": message}
        if isinstance(msg, dict):
            for k in ("view", "seq", "type", "plot", "slot"):  # slot: whose frame (a pane's or the main one)
                if k in msg and isinstance(msg[k], (str, int)) and not isinstance(msg[k], bool):
                    out["request_" + k if k == "type" else k] = msg[k] if not isinstance(msg[k], str) else msg[k][:64]
        self.errors.append(json.dumps(out))
        self.wake.set()

    def _post(self, slot, binary: bool, payload):
        self.outbox.pop(slot, None)
        self.outbox[slot] = (binary, payload)
        self.wake.set()

    def deliver(self, job: Job, result, error, busy: bool):
        info = job.info
        if error is not None:
            return self.error(f"{info['type']} failed: {type(error).__name__}: {error}", info)
        base = {"type": info["type"], "view": info["view"], "seq": info["seq"]}
        if info["type"] == "frame":
            meta, data = result
            # server_ms: from the request's arrival to its reply queued (render_ms of it in the worker)
            h = json.dumps({**base, **meta, "slot": info["slot"], "busy": busy,
                            "server_ms": round((time.monotonic() - job.t) * 1e3, 2)}).encode()
            self._post(job.slot, True, (struct.pack("<I", len(h)) + h, data))
            if self.metrics is not None:
                self.metrics.frame_sent()
        elif info["type"] == "probe":
            self._post(job.slot, False, json.dumps({**base, **result}))
        elif info["type"] == "ab":  # lecture.compare.job_ab: three JPEGs, their lengths in the header
            meta, data = result
            h = json.dumps({**base, **meta, "slot": "ab", "busy": busy}).encode()
            self._post(job.slot, True, (struct.pack("<I", len(h)) + h, data))
        elif info["type"] == "ab_probe":
            self._post(job.slot, False, json.dumps({**base, **result, "slot": "ab"}))
        elif info["type"] == "plot":
            head = json.dumps({**base, "plot": info["plot"]})
            self._post(job.slot, False, head[:-1] + ', "data": ' + result + "}")
        else:
            data, pick = result
            from .lobe import text_px  # its smallest text, in image pixels (the page's text report)
            h = json.dumps({**base, "pick": pick, "text_px": text_px(job.args[1].get("size", (512, 512)))}).encode()
            self._post(job.slot, True, (struct.pack("<I", len(h)) + h, data))

    async def _send_loop(self):
        try:
            while not self.closed:
                await self.wake.wait()
                self.wake.clear()
                while (self.errors or self.outbox) and not self.closed:
                    if self.errors:
                        await self.ws.send_text(self.errors.popleft())
                        continue
                    _, (binary, payload) = self.outbox.popitem(last=False)
                    if binary:
                        await self.ws.send_bytes(payload[0] + payload[1])
                    else:
                        await self.ws.send_text(payload)
        except (WebSocketDisconnect, RuntimeError, OSError):
            self.closed = True
        except asyncio.CancelledError:
            pass

    # -- requests ----------------------------------------------------------------------------------
    def _rate_ok(self) -> bool:
        now = time.monotonic()
        self.tokens = min(BURST, self.tokens + (now - self.t_tokens) * RATE)
        self.t_tokens = now
        if self.tokens >= 1:
            self.tokens -= 1
            return True
        return False

    async def on_message(self, text: str):
        if not self._rate_ok():
            # a flood: coalesced to its newest message, sent on when the limit allows
            if self.deferred is None:
                asyncio.get_running_loop().call_later(1.0 / RATE + 0.05, self._replay)
            self.deferred = text
            self.dropped += 1
            now = time.monotonic()
            if now - self.limit_told > 1.0:
                self.limit_told = now
                if self.metrics is not None:
                    self.metrics.refused.labels("rate").inc(self.dropped)
                self.error(f"too many messages: at most {RATE:g} a second per connection; "
                           f"{self.dropped} were coalesced (only the newest is served)")
                self.dropped = 0
            return
        try:
            msg = parse_message(text)
        except BadRequest as e:
            return self.error(str(e))
        try:
            job = self._job(msg)
            self.scheduler.submit(self, job)
            if job.info["type"] == "frame" and msg.get("plots") is not None:
                self._bundled_plots(msg, job)
        except Refused as e:
            if self.metrics is not None:
                self.metrics.refused.labels("outstanding").inc()
            return self.error(str(e), msg)
        except (BadRequest, ParamError, SlideError) as e:
            return self.error(str(e), msg)
        except Exception as e:  # noqa: BLE001 - never let one message take the socket down
            return self.error(f"bad message: {type(e).__name__}: {str(e)[:120]}", msg)

    def _bundled_plots(self, msg: dict, frame: Job):
        """A frame request may carry its page's 2D plot requests for the same state
        (``plots: [{plot, options, seq}]``, at most MAX_BUNDLED): each is queued as if sent on its
        own, with the frame's validated parameters; a bad one gets its own error."""
        plots = msg["plots"]
        if not isinstance(plots, list) or len(plots) > MAX_BUNDLED:
            return self.error(f"plots must be a list of at most {MAX_BUNDLED} plot requests "
                              "{plot, options, seq}", {"view": msg.get("view"), "type": "plot"})
        for p in plots:
            if not isinstance(p, dict):
                self.error("each of plots must be an object {plot, options, seq}", {"view": msg.get("view"), "type": "plot"})
                continue
            sub = {**p, "type": "plot", "view": msg["view"]}
            try:
                self.scheduler.submit(self, self._job(sub, P=frame.args[0]))
            except Refused as e:
                self.error(str(e), sub)
            except (BadRequest, ParamError, SlideError) as e:
                self.error(str(e), sub)

    def _replay(self):
        text, self.deferred = self.deferred, None
        if text is not None and not self.closed:
            self.tokens = max(self.tokens, 1.0)
            asyncio.get_running_loop().create_task(self.on_message(text))

    def _job(self, msg: dict, P: dict | None = None) -> Job:
        kind = msg.get("type", "frame")
        if kind not in MESSAGE_TYPES:
            raise BadRequest(f"type={str(kind)[:20]!r} is not allowed: one of {', '.join(MESSAGE_TYPES)}")
        demo = _demo(msg.get("view"))
        seq = _int(msg, "seq", 0, 2 ** 53)
        if P is None:
            P, pk = _validated(demo, msg["view"], msg.get("params", {}))
        else:
            pk = params_key(P)
        info = {"type": kind, "view": msg["view"], "seq": seq}
        if kind == "frame":
            size = _int(msg, "size", MIN_SIZE, MAX_SIZE, 512)
            draft = msg.get("draft", False)
            if not isinstance(draft, bool):
                raise BadRequest(f"draft={str(draft)[:20]!r} is not allowed: true or false")
            quality = DRAFT_QUALITY if draft else FRAME_QUALITY
            slot = msg.get("slot", "main")
            if slot not in ("main", "compare"):
                raise BadRequest(f"slot={str(slot)[:20]!r} is not allowed: main or compare")
            info["slot"] = slot

            def frame_job(size):
                return Job(("frame", info["view"], slot), ("frame", pk, size, "jpeg", quality), "render",
                           jobs.job_frame, (P, size, "jpeg", quality), kind="frame", draft=draft, info=info,
                           shrink=lambda j: frame_job(min(size, BUSY_DRAFT_SIZE)))
            return frame_job(size)
        if kind in ("ab", "ab_probe"):  # the A/B mode (lecture.compare): {params, a, b}, checked by the demo
            from . import compare
            A, B = compare.parse_ab(msg, demo)
            size = _int(msg, "size", MIN_SIZE, compare.MAX_SIZE, 320)
            info["slot"] = "ab"
            ka, kb = params_key(A), params_key(B)
            if kind == "ab":
                quality = DRAFT_QUALITY if msg.get("draft") is True else FRAME_QUALITY
                return Job(("ab", info["view"]), ("ab", ka, kb, size, quality), "render", compare.job_ab,
                           (A, B, size, quality), kind="frame", draft=msg.get("draft") is True, info=info)
            x, y = _int(msg, "x", 0, size - 1), _int(msg, "y", 0, size - 1)
            return Job(("ab_probe", info["view"]), ("ab_probe", ka, kb, size, x, y), "render",
                       compare.job_ab_probe, (A, B, size, x, y), kind="probe", info=info)
        if kind == "probe":
            size = _int(msg, "size", MIN_SIZE, MAX_SIZE, 512)
            x, y = _int(msg, "x", 0, size - 1), _int(msg, "y", 0, size - 1)
            return Job(("probe", info["view"]), ("probe", pk, size, x, y), "render", jobs.job_probe,
                       (P, size, x, y), kind="probe", info=info)
        if kind == "plot":
            plot = msg.get("plot")
            if plot not in demo.plots or plot == "lobe":
                raise BadRequest(f"plot={str(plot)[:20]!r} is not allowed here: one of "
                                 f"{', '.join(p for p in demo.plots if p != 'lobe') or 'none'}")
            info["plot"] = plot
            options = _plot_options(msg.get("options", {}), P)
            return Job(("plot", info["view"], plot), ("plot", plot, pk, json.dumps(options, sort_keys=True)),
                       "render", jobs.job_plot, (plot, P, options), kind="plot", info=info)
        options = _lobe_options(msg.get("options", {}), P)
        return Job(("lobe", info["view"]), ("lobe", pk, json.dumps(options, sort_keys=True)), "lobe",
                   jobs.job_lobe, (P, options), kind="lobe", info=info)

    def close(self):
        self.closed = True
        self.scheduler.remove(self)
        self.sender.cancel()


TEXTURES = jobs.TEXTURES


_VALIDATED: OrderedDict = OrderedDict()  # (view, the request's own params) -> (P, its key): a room's
_VALIDATED_MAX = 512                    # followers ask for the same state, each validated once


def _validated(demo, view: str, params) -> tuple[dict, str]:
    """``demo.validate(params)`` and its canonical key, remembered for recent identical params
    (dozens of followers send the same state at once; the key's text costs more than the check)."""
    try:
        # the type too: true and 1 are equal in Python but not the same request
        memo = (view, tuple(sorted((k, type(v).__name__, tuple(v) if isinstance(v, list) else v)
                                   for k, v in params.items())))
        hash(memo)
    except (AttributeError, TypeError):  # not an object of plain values: validate says what is wrong
        memo = None
    if memo is not None and memo in _VALIDATED:
        _VALIDATED.move_to_end(memo)
        P, pk = _VALIDATED[memo]
        return dict(P), pk
    P = demo.validate(params)
    pk = params_key(P)
    if memo is not None:
        _VALIDATED[memo] = (dict(P), pk)
        while len(_VALIDATED) > _VALIDATED_MAX:
            _VALIDATED.popitem(last=False)
    return P, pk


def _plot_options(o, P) -> dict:
    if not isinstance(o, dict):
        raise BadRequest("options must be an object")
    out = {}
    for k in ("cos_weighted", "log"):
        if k in o:
            if not isinstance(o[k], bool):
                raise BadRequest(f"options.{k} must be true or false")
            out[k] = o[k]
    if o.get("term") is not None:
        from .params import VIEWS
        if o["term"] not in VIEWS:
            raise BadRequest(f"options.term is not allowed: one of {', '.join(VIEWS)}")
        out["term"] = o["term"]
    return out


def _lobe_options(o, P) -> dict:
    if not isinstance(o, dict):
        raise BadRequest("options must be an object")
    out = {}
    for k, lo, hi in (("azimuth", -360.0, 360.0), ("elevation", -89.0, 89.0)):
        if k in o:
            v = o[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                raise BadRequest(f"options.{k}={v!r} is not allowed: a number from {lo:g} to {hi:g}")
            out[k] = float(v)
    if "size" in o:
        v = o["size"]
        if isinstance(v, bool) or not isinstance(v, int) or not 64 <= v <= 1024:
            raise BadRequest("options.size is not allowed: an integer from 64 to 1024")
        out["size"] = (v, v)
    if o.get("term") is not None:
        from .params import VIEWS
        if o["term"] not in VIEWS:
            raise BadRequest(f"options.term is not allowed: one of {', '.join(VIEWS)}")
        out["term"] = o["term"]
    return out


# -- the page --------------------------------------------------------------------------------------
def render_page(classroom: bool = False) -> str:
    slides = load_deck(SLIDES_DIR)
    sections = []
    # the A/B conventions are the same for every demo: said once in the page (compare.js reads them
    # from window.__pbrAbConventions), not in each of 20 declarations (half their bytes)
    decls = {s.id: s.demo.public() for s in slides if s.demo is not None}
    shared = next(iter(decls.values()), {}).get("ab_conventions")
    for s in slides:
        attrs = f' id="{html.escape(s.id)}" data-file="{html.escape(s.file)}"'
        if s.demo is not None:
            decl = decls[s.id]
            if decl.get("ab_conventions") == shared:
                decl = {k: v for k, v in decl.items() if k != "ab_conventions"}
            # in single quotes: the JSON's double quotes need no escape
            # text-table: the slide's text has a table (a wider text column, deck.css)
            cls = "has-demo text-table" if "<table" in s.html else "has-demo"
            attrs += " data-demo='" + _attr(json.dumps(decl, separators=(",", ":"))) + f"' class=\"{cls}\""
        # a slide's images load when it is shown, not with the page: the stills and texture maps
        # of other slides would otherwise take the render worker from the first frame
        text = s.html.replace("<img ", '<img loading="lazy" ') if "loading=" not in s.html else s.html
        body = f'<div class="slide-text">{text}</div>'
        if s.demo is not None:
            body += '<div class="demo-host"></div>'
        sections.append(f'<section{attrs}>{body}<aside class="notes">{s.notes_html}</aside></section>')
    demo_ids = json.dumps([s.id for s in slides if s.demo is not None])
    if shared is not None:
        demo_ids += ";\nwindow.__pbrAbConventions = " + json.dumps(shared, separators=(",", ":")).replace("</", "<\\/")
    return PAGE.replace("{version}", __version__).replace("{demo_ids}", demo_ids).replace(
        "{boot}", (PRESENTER_BOOT if classroom else "") + BOOT).replace(
        "{classroom}", CLASSROOM_SCRIPTS if classroom else "").replace("{sections}", "\n".join(sections)).replace("{modulepreload}", MODULEPRELOAD).replace(
        "{fontpreload}", theme_preloads())


def _attr(text: str) -> str:
    """Text for an HTML attribute in single quotes."""
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace("'", "&#x27;")


_IMPORT = re.compile(r'^\s*(?:import|export)\b[^;"]*?(?:from\s+)?"\./([\w.-]+\.js)"', re.M)


def _imports(entry: str) -> list[str]:
    """The ES modules ``entry`` loads (itself and what it imports, transitively), in lecture/web."""
    seen: set[str] = set()
    todo = [entry]
    while todo:
        name = todo.pop()
        if name not in seen:
            seen.add(name)
            todo += _IMPORT.findall((WEB / name).read_text())
    return sorted(seen)


# the modules the page's entry (main.js) loads are fetched at once, not one import level after
# another (the static copy's own entry and classroom.js are not among them)
MODULEPRELOAD = "\n".join(f'<link rel="modulepreload" href="/static/{name}">' for name in _imports("main.js"))


PAGE = """<!doctype html>
<html lang="en"><head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>Introduction to Physically Based Rendering</title>
<script>window.__pbrDemoIds = {demo_ids};
{boot}</script>
<link rel="stylesheet" href="/vendor/reveal.js/reset.css">
<link rel="stylesheet" href="/vendor/reveal.js/reveal.css">
<link rel="stylesheet" href="/vendor/reveal.js/theme/black.css">
{fontpreload}
<link rel="stylesheet" href="/vendor/katex/katex.min.css">
<link rel="stylesheet" href="/static/deck.css">
<link rel="stylesheet" href="/vendor/uplot/uPlot.min.css">
<link rel="stylesheet" href="/static/plot.css">
{modulepreload}
</head><body>
<div class="reveal"><div class="slides">
{sections}
</div></div>
<script src="/vendor/reveal.js/reveal.js"></script>
<script src="/vendor/uplot/uPlot.iife.min.js"></script>
<script src="/static/plot.js"></script>
<script type="module" src="/static/main.js"></script>
{classroom}</body></html>
"""


# Classroom mode only (lecture/classroom.py, lecture/web/classroom.js). reveal.js's responsive scroll
# view, entered below 435 px, is kept off: leaving it rebuilds the slides from HTML, which would drop
# every live demo; classroom.js lays out phones itself.
CLASSROOM_SCRIPTS = """<script>Reveal.configure({scrollActivationWidth: null});</script>
<script type="module" src="/static/classroom.js"></script>
"""
# a presenter link's token (#presenter=TOKEN, a fragment: never sent to a server) goes to this tab's
# sessionStorage and out of the URL before anything reads it
PRESENTER_BOOT = """(() => {
  const m = location.hash.match(/^#presenter=([A-Za-z0-9_-]+)/);
  if (m) { sessionStorage.setItem("pbrPresenterToken", m[1]); history.replaceState(null, "", location.pathname + location.search + "#/"); }
})();
"""


# Before the libraries load: open the socket and ask for the first frame of the slide the URL
# names, so the render overlaps the page's start-up. transport.js adopts the socket and its replies.
BOOT = """(() => {
  if (/receiver/i.test(location.search)) return;
  const id = decodeURIComponent((location.hash.match(/^#\\/([^/?#]+)/) || [])[1] || "");
  const ws = new WebSocket((location.protocol === "https:" ? "wss" : "ws") + "://" + location.host + "/ws");
  ws.binaryType = "arraybuffer";
  const boot = window.__pbrBoot = { ws, early: [], open: false };
  boot.t = { created: performance.now() };
  ws.onmessage = (e) => { boot.early.push(e.data); boot.t.message = boot.t.message || performance.now(); };
  ws.onopen = () => {
    boot.open = true; boot.t.open = performance.now();
    if (!window.__pbrDemoIds.includes(id)) return;
    const params = {};
    // the demo's parameters (not its A/B mode's ab, A.*, B.*: url.js)
    for (const [k, v] of new URLSearchParams(location.search)) if (k.startsWith(id + ".") && !/^(ab$|[AB][.])/.test(k.slice(id.length + 1))) params[k.slice(id.length + 1)] = v;
    ws.send(JSON.stringify({ type: "frame", view: id, seq: 0, size: 512, params }));
  };
})();"""


def serve(host: str = "127.0.0.1", port: int = 8000, classroom: bool = False,
          allow_origins: list[str] | None = None):
    """Ctrl-C or SIGTERM stop the server and its workers without a traceback (uvicorn handles
    both; the workers ignore them and are stopped by the server)."""
    import uvicorn
    from .net import HttpProtocol, WebSocketProtocol
    print(f"PBR Lecture {__version__}: http://{host}:{port}/  (Ctrl-C stops)", flush=True)
    room = None
    if classroom:
        from .classroom import make_room
        # several processes serving one room (make cluster) share a token and the balancer's address
        from .cluster import store_from_env  # in Redis when PBR_REDIS_URL is set, else in process
        room = make_room(host, port, store=store_from_env(), token=os.environ.get("PBR_CLASSROOM_TOKEN") or None,
                         audience_url=os.environ.get("PBR_CLASSROOM_URL") or None)
        print(f"Classroom mode.\n  presenter (keep this link to yourself): {room.presenter_url}\n"
              f"  audience (on the title slide, with its QR code): {room.audience_url}", flush=True)
    # frames up to 1 MiB reach the app, which answers anything over MAX_MESSAGE with a clear error
    # on the same socket; only beyond that does the WebSocket layer itself close the connection
    config = uvicorn.Config(create_app(classroom=room, allow_origins=allow_origins), host=host, port=port,
                            log_level="warning", ws_max_size=1 << 20, http=HttpProtocol, ws=WebSocketProtocol,
                            # JPEG frames and PNG lobes do not compress: deflating every message
                            # cost CPU on both ends (zlib here, inflate in the browser) for nothing
                            ws_per_message_deflate=False, timeout_graceful_shutdown=3)
    _Server(config).run()
    print("PBR Lecture stopped.", flush=True)


def _uvicorn_server():
    import contextlib
    import signal
    import uvicorn

    class Server(uvicorn.Server):
        @contextlib.contextmanager
        def capture_signals(self):
            """As uvicorn's, except that the signal is not raised again once the server has
            stopped (uvicorn does, so SIGINT ends in a KeyboardInterrupt traceback): Ctrl-C and
            SIGTERM end in a clean exit."""
            old = {s: signal.signal(s, self.handle_exit) for s in (signal.SIGINT, signal.SIGTERM)}
            try:
                yield
            finally:
                for s, h in old.items():
                    signal.signal(s, h)
    return Server


def _Server(config):
    return _uvicorn_server()(config)
