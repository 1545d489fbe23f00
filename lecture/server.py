"""The web app: the deck page, its assets (served locally, no CDN), the WebSocket that streams
demo frames, and HTTP endpoints for stills, exports, textures and plots.

The server process does no GL: every render happens in a worker process (lecture.workers).
Per connection and per demo, only the newest request is kept (latest-wins); a bad message gets an
error on its own socket and nothing else is disturbed.
"""
from __future__ import annotations

import asyncio
import html
import json
import os
import struct
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles

from . import __version__
from .params import ParamError
from .slides import SLIDES_DIR, SlideError, load_deck
from . import workers

ROOT = Path(__file__).resolve().parent.parent
WEB = Path(__file__).resolve().parent / "web"
NODE_MODULES = Path(os.environ.get("PBR_NODE_MODULES", ROOT / "node_modules"))
MAX_MESSAGE = 16 * 1024
MIN_SIZE, MAX_SIZE, MAX_EXPORT = 32, 1024, 4096
MESSAGE_TYPES = ("frame", "probe", "plot", "lobe", "ab", "ab_probe")  # ab: lecture.compare
FRAME_QUALITY, DRAFT_QUALITY = 90, 75  # JPEG quality of a frame at rest and while a slider moves


class BadRequest(ValueError):
    pass


def _demos():
    return {s.id: s.demo for s in load_deck(SLIDES_DIR) if s.demo is not None}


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


def create_app(render_workers: int | None = None, warm: bool = True, classroom=None) -> FastAPI:
    n = render_workers or int(os.environ.get("PBR_RENDER_WORKERS", "2"))
    render_pool = workers.Pool("render", n, workers._init_render_worker)
    lobe_pool = workers.Pool("lobe", 1, workers._init_lobe_worker)

    @asynccontextmanager
    async def lifespan(app):
        load_deck(SLIDES_DIR)  # a bad slide fails the start, naming its file and field
        if warm:
            loop = asyncio.get_running_loop()
            await loop.run_in_executor(None, render_pool.warm)
            # the lobe worker starts in the background; the deck is usable at once
            loop.run_in_executor(None, lobe_pool.warm)
        yield
        for pool in (render_pool, lobe_pool):
            pool.shutdown()

    app = FastAPI(title="PBR Lecture", version=__version__, lifespan=lifespan)
    app.state.render_pool, app.state.lobe_pool = render_pool, lobe_pool
    app.mount("/static", StaticFiles(directory=WEB), name="static")
    for pkg in ("reveal.js", "katex", "uplot"):
        d = NODE_MODULES / pkg / "dist"
        if d.is_dir():
            app.mount(f"/vendor/{pkg}", CachedStaticFiles(directory=d), name=pkg)

    @app.get("/", response_class=HTMLResponse)
    async def index():
        if not (NODE_MODULES / "reveal.js" / "dist").is_dir():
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
    async def texture(name: str, size: int = 256):
        """The procedural brick wall's maps (albedo, roughness, metalness, normal, height)."""
        from . import textures
        if name not in TEXTURES:
            raise HTTPException(404, f"unknown texture {name[:40]!r}: allowed {', '.join(TEXTURES)}")
        if not 16 <= size <= 1024:
            raise HTTPException(400, f"size={size} is not allowed: from 16 to 1024")
        data = await asyncio.get_running_loop().run_in_executor(None, _texture_png, name, size)
        return Response(data, media_type="image/png")

    @app.get("/healthz")
    async def healthz():
        return {"ok": True, "version": __version__, "render_restarts": render_pool.restarts}

    async def _http_frame(view: str, request: Request, fmt: str, default_size: int, max_size: int):
        try:
            demo = _demo(view)
            size = int(request.query_params.get("size", default_size))
            if not MIN_SIZE <= size <= max_size:
                raise BadRequest(f"size={size} is not allowed: from {MIN_SIZE} to {max_size}")
            P = demo.validate(_query_params(request))
        except (BadRequest, ParamError, ValueError) as e:
            raise HTTPException(400, str(e))
        meta, data = await render_pool.run(workers.job_frame, P, size, fmt)
        return Response(data, media_type="image/jpeg" if fmt == "jpeg" else "image/png",
                        headers={"X-Scale-Max": str(meta["scale_max"] or ""), "Cache-Control": "no-store"})

    @app.get("/api/still/{view}.jpg")
    async def still(view: str, request: Request):
        """A still frame (the speaker view's previews use these instead of live streams)."""
        return await _http_frame(view, request, "jpeg", 384, MAX_SIZE)

    @app.get("/api/export/{view}.png")
    async def export(view: str, request: Request):
        """The demo as it is on screen, at high resolution, as PNG: the same supersampled render
        as `pbr-lecture figures` (lecture.figures.render_image), in a render worker."""
        try:
            demo = _demo(view)
            size = int(request.query_params.get("size", 2048))
            if not MIN_SIZE <= size <= MAX_EXPORT:
                raise BadRequest(f"size={size} is not allowed: from {MIN_SIZE} to {MAX_EXPORT}")
            P = demo.validate(_query_params(request))
        except (BadRequest, ParamError, ValueError) as e:
            raise HTTPException(400, str(e))
        data = await render_pool.run(workers.job_export, P, size)
        return Response(data, media_type="image/png", headers={"Cache-Control": "no-store"})

    @app.websocket("/ws")
    async def ws_endpoint(ws: WebSocket):
        await ws.accept()
        session = Session(ws, render_pool, lobe_pool)
        try:
            while True:
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    break
                if message.get("text") is not None:
                    await session.on_message(message["text"])
                else:
                    await session.error("binary messages are not accepted: send JSON text")
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            session.close()

    if classroom is not None:  # `serve --classroom`: lecture.classroom's routes (state sync, QR)
        from .classroom import mount
        mount(app, classroom, _demos, lambda: [s.id for s in load_deck(SLIDES_DIR)])
    return app


class CachedStaticFiles(StaticFiles):
    """Front-end libraries are pinned by package-lock.json: the browser may keep them for a day."""

    def file_response(self, *args, **kwargs):
        response = super().file_response(*args, **kwargs)
        response.headers["Cache-Control"] = "public, max-age=86400"
        return response


class Session:
    """One page's socket: validation, latest-wins per (demo, message type), replies."""

    def __init__(self, ws: WebSocket, render_pool, lobe_pool):
        self.ws, self.render_pool, self.lobe_pool = ws, render_pool, lobe_pool
        self.pending: dict[tuple, dict] = {}
        self.tasks: dict[tuple, asyncio.Task] = {}
        self.send_lock = asyncio.Lock()
        self.closed = False
        self.frames_idle = asyncio.Event()  # plots wait while a frame renders: frames first
        self.frames_idle.set()
        self.frames_running = 0

    async def error(self, message: str, msg: dict | None = None):
        out = {"type": "error", "message": message}
        if isinstance(msg, dict):
            for k in ("view", "seq", "type"):
                if k in msg and isinstance(msg[k], (str, int)) and not isinstance(msg[k], bool):
                    out["request_" + k if k == "type" else k] = msg[k] if not isinstance(msg[k], str) else msg[k][:64]
        await self.send_text(out)

    async def send_text(self, obj):
        if self.closed:
            return
        async with self.send_lock:
            await self.ws.send_text(json.dumps(obj))

    async def send_binary(self, header: dict, data: bytes):
        if self.closed:
            return
        h = json.dumps(header).encode()
        async with self.send_lock:
            await self.ws.send_bytes(struct.pack("<I", len(h)) + h + data)

    async def on_message(self, text: str):
        if len(text) > MAX_MESSAGE:
            return await self.error(f"message of {len(text)} bytes is too large: at most {MAX_MESSAGE}")
        try:
            msg = json.loads(text)
        except (json.JSONDecodeError, RecursionError):
            return await self.error("message is not valid JSON")
        if not isinstance(msg, dict):
            return await self.error("message must be a JSON object {type, view, seq, params}")
        try:
            kind = msg.get("type", "frame")
            if kind not in MESSAGE_TYPES:
                raise BadRequest(f"type={str(kind)[:20]!r} is not allowed: one of {', '.join(MESSAGE_TYPES)}")
            demo = _demo(msg.get("view"))
            seq = _int(msg, "seq", 0, 2 ** 53)
            P = demo.validate(msg.get("params", {}))
            job = {"type": kind, "view": msg["view"], "seq": seq, "P": P}
            if kind == "frame":
                job["size"] = _int(msg, "size", MIN_SIZE, MAX_SIZE, 512)
                draft = msg.get("draft", False)
                if not isinstance(draft, bool):
                    raise BadRequest(f"draft={str(draft)[:20]!r} is not allowed: true or false")
                job["quality"] = DRAFT_QUALITY if draft else FRAME_QUALITY
                slot = msg.get("slot", "main")
                if slot not in ("main", "compare"):
                    raise BadRequest(f"slot={str(slot)[:20]!r} is not allowed: main or compare")
                job["slot"] = slot
            elif kind in ("ab", "ab_probe"):  # the A/B mode: {params, a, b}, validated by the demo
                from . import compare
                job["A"], job["B"] = compare.parse_ab(msg, demo)
                job["slot"] = "ab"
                job["size"] = _int(msg, "size", MIN_SIZE, compare.MAX_SIZE, 320)
                if kind == "ab":
                    job["quality"] = DRAFT_QUALITY if msg.get("draft") is True else FRAME_QUALITY
                else:
                    job["x"] = _int(msg, "x", 0, job["size"] - 1)
                    job["y"] = _int(msg, "y", 0, job["size"] - 1)
            elif kind == "probe":
                job["size"] = _int(msg, "size", MIN_SIZE, MAX_SIZE, 512)
                job["x"] = _int(msg, "x", 0, job["size"] - 1)
                job["y"] = _int(msg, "y", 0, job["size"] - 1)
            elif kind == "plot":
                plot = msg.get("plot")
                if plot not in demo.plots or plot == "lobe":
                    raise BadRequest(f"plot={str(plot)[:20]!r} is not allowed here: one of "
                                     f"{', '.join(p for p in demo.plots if p != 'lobe') or 'none'}")
                job["plot"] = plot
                job["options"] = _plot_options(msg.get("options", {}), P)
            else:
                job["options"] = _lobe_options(msg.get("options", {}), P)
        except (BadRequest, ParamError, SlideError) as e:
            return await self.error(str(e), msg)
        except Exception as e:  # noqa: BLE001 - never let one message take the socket down
            return await self.error(f"bad message: {type(e).__name__}", msg)
        key = (job["type"], job["view"], job.get("plot") or job.get("slot"))
        self.pending[key] = job  # latest wins: an older pending request is dropped
        if key not in self.tasks:
            self.tasks[key] = asyncio.create_task(self._drain(key))

    async def _drain(self, key):
        try:
            while key in self.pending and not self.closed:
                job = self.pending.pop(key)
                try:
                    await self._serve(job)
                except (WebSocketDisconnect, RuntimeError):
                    self.closed = True
                except Exception as e:  # noqa: BLE001 - a failed job is reported, the socket lives on
                    await self.error(f"{job['type']} failed: {type(e).__name__}: {e}", job)
        finally:
            self.tasks.pop(key, None)

    async def _serve(self, job):
        base = {"type": job["type"], "view": job["view"], "seq": job["seq"]}
        if job["type"] == "frame":
            self.frames_running += 1
            self.frames_idle.clear()
            try:
                meta, data = await self.render_pool.run(workers.job_frame, job["P"], job["size"], "jpeg",
                                                    job["quality"])
            finally:
                self.frames_running -= 1
                if not self.frames_running:
                    self.frames_idle.set()
            await self.send_binary({**base, **meta, "slot": job["slot"]}, data)
        elif job["type"] == "probe":
            out = await self.render_pool.run(workers.job_probe, job["P"], job["size"], job["x"], job["y"])
            await self.send_text({**base, **out})
        elif job["type"] in ("ab", "ab_probe"):
            from . import compare
            if job["type"] == "ab":
                meta, data = await self.render_pool.run(compare.job_ab, job["A"], job["B"], job["size"], job["quality"])
                await self.send_binary({**base, **meta, "slot": "ab"}, data)
            else:
                out = await self.render_pool.run(compare.job_ab_probe, job["A"], job["B"], job["size"], job["x"], job["y"])
                await self.send_text({**base, **out, "slot": "ab"})
        elif job["type"] == "plot":
            # plot data is numpy and takes under a millisecond: the render workers compute it
            # (a process of its own for it measured slower: one more process sharing two cores),
            # after this page's frame in flight, so the two never compete for the cores
            await self.frames_idle.wait()
            out = await self.render_pool.run(workers.job_plot, job["plot"], job["P"], job["options"])
            await self.send_text({**base, "plot": job["plot"], "data": out})
        else:
            data, pick = await self.lobe_pool.run(workers.job_lobe, job["P"], job["options"])
            await self.send_binary({**base, "pick": pick}, data)

    def close(self):
        self.closed = True
        for t in self.tasks.values():
            t.cancel()


TEXTURES = ("albedo", "roughness", "metalness", "normal", "height")


def _texture_png(name: str, size: int) -> bytes:
    import io
    from PIL import Image
    from . import textures
    buf = io.BytesIO()
    Image.fromarray(textures.to_uint8(textures.generate(name, size))).save(buf, format="PNG")
    return buf.getvalue()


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
    for s in slides:
        attrs = f' id="{html.escape(s.id)}" data-file="{html.escape(s.file)}"'
        if s.demo is not None:
            attrs += f' data-demo="{html.escape(json.dumps(s.demo.public()))}" class="has-demo"'
        body = f'<div class="slide-text">{s.html}</div>'
        if s.demo is not None:
            body += '<div class="demo-host"></div>'
        sections.append(f'<section{attrs}>{body}<aside class="notes">{s.notes_html}</aside></section>')
    demo_ids = json.dumps([s.id for s in slides if s.demo is not None])
    return PAGE.replace("{version}", __version__).replace("{demo_ids}", demo_ids).replace(
        "{boot}", (PRESENTER_BOOT if classroom else "") + BOOT).replace(
        "{classroom}", CLASSROOM_SCRIPTS if classroom else "").replace("{sections}", "\n".join(sections)).replace("{modulepreload}", MODULEPRELOAD)


# the page's ES modules (lecture/web/*.js but plot.js, a classic script) are fetched at once, not
# one import level after another
MODULEPRELOAD = "\n".join(f'<link rel="modulepreload" href="/static/{p.name}">'
                          for p in sorted(WEB.glob("*.js")) if p.name != "plot.js")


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
    for (const [k, v] of new URLSearchParams(location.search)) if (k.startsWith(id + ".")) params[k.slice(id.length + 1)] = v;
    ws.send(JSON.stringify({ type: "frame", view: id, seq: 0, size: 512, params }));
  };
})();"""


def serve(host: str = "127.0.0.1", port: int = 8000, classroom: bool = False):
    import uvicorn
    print(f"PBR Lecture {__version__}: http://{host}:{port}/  (Ctrl-C stops)", flush=True)
    room = None
    if classroom:
        from .classroom import make_room
        room = make_room(host, port)
        print(f"Classroom mode.\n  presenter (keep this link to yourself): {room.presenter_url}\n"
              f"  audience (on the title slide, with its QR code): {room.audience_url}", flush=True)
    # frames up to 1 MiB reach the app, which answers anything over MAX_MESSAGE with a clear error
    # on the same socket; only beyond that does the WebSocket layer itself close the connection
    uvicorn.run(create_app(classroom=room), host=host, port=port, log_level="warning", ws_max_size=1 << 20)
    print("PBR Lecture stopped.", flush=True)
