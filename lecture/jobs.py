"""What runs inside a worker process: the initializers and the job functions.

This module sits below both lecture.workers (the pools that run these jobs for the server) and
lecture.figures (whose own figure jobs build on :func:`renderer`): it imports neither, so the two
no longer import each other.

- a render worker owns one moderngl EGL context (lecture.render.Renderer, created in the worker's
  main thread and used only there): frames, probes, 2D plot data (numpy);
- a lobe worker owns pyvista/VTK (its own process: VTK and moderngl EGL break each other);
- the heavy worker (exports, textures, figures) is a render worker at a lower CPU priority, so
  heavy work never delays a live frame.
"""
from __future__ import annotations

import os
import time

_renderer = None


def renderer():
    """This process's Renderer (made by :func:`init_render_worker`)."""
    return _renderer


def _exit_with_parent():
    """Workers end when the server does, even if it was killed without a chance to stop them.
    Ctrl-C and SIGTERM go to the whole process group (a terminal, `docker stop`, systemd): the
    server handles them and stops its workers, which ignore both themselves (no traceback from
    each of them, no pool broken under the server while it shuts down)."""
    import signal
    import threading
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    parent = os.getppid()

    def watch():
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(0)
    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def init_render_worker():
    global _renderer
    _exit_with_parent()
    from .render import Renderer
    _renderer = Renderer()
    if os.environ.get("PBR_ENV_FILE"):
        _renderer.load_environment(os.environ["PBR_ENV_FILE"])
    if os.environ.get("PBR_NORMAL_MAP_FILE"):
        _renderer.load_normal_map(os.environ["PBR_NORMAL_MAP_FILE"])
    from . import plots
    plots.warm()  # the plots' cached tables (directional albedo) are built before the first request
    # compile every program variant the slides start with (and their other views) up front:
    # the first frame of a slide must not wait for a shader compile
    from .slides import SLIDES_DIR, load_deck
    seen = set()
    for s in load_deck(SLIDES_DIR):
        if s.demo is None:
            continue
        for view in s.demo.views:
            P = s.demo.validate({"view": view})
            key = tuple(sorted((k, str(v)) for k, v in P.items() if k in ("view", "display", "tonemap", "encoding", "shape", "lighting", "normal_map")))
            if key not in seen:
                seen.add(key)
                try:
                    _renderer.render(P, 16)
                except Exception:  # noqa: BLE001 - a warm-up failure shows up on the real request
                    pass


def init_heavy_worker():
    """A render worker that runs only when the cores are otherwise idle (Linux SCHED_IDLE: a CFS
    weight of 3 against a live worker's 1024; nice 10, a weight of 110, where SCHED_IDLE is not
    available), so exports and figures never take the cores from live frames; they finish in the
    gaps and once a drag rests."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        os.nice(10)
    os.environ.setdefault("LP_NUM_THREADS", "1")  # llvmpipe: one thread, one core at most
    init_render_worker()


def init_texture_worker():
    """Textures are numpy only: no GL context, a light start; nice 5 (about a quarter of a live
    worker's share of a core under contention: the page's texture images still come quickly,
    a 1024 px set never takes the cores from frames)."""
    _exit_with_parent()
    os.nice(5)


def init_lobe_worker():
    _exit_with_parent()
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    # VTK renders on llvmpipe too: one thread, so a lobe never takes both cores from the frames
    os.environ.setdefault("LP_NUM_THREADS", "1")
    from . import lobe
    from .params import validate
    lobe.render_lobe(validate({}), size=(64, 64))  # import VTK and build the plotter now


def _jpeg(img, quality=88) -> bytes:
    import simplejpeg
    # 4:2:0 chroma halves the bytes to encode, send and decode; the ball's shading is smooth
    return simplejpeg.encode_jpeg(img, quality=quality, colorspace="RGBX", colorsubsampling="420")


def job_frame(P: dict, size: int, fmt: str = "jpeg", quality: int = 90) -> tuple[dict, bytes]:
    from .display import resolve_display
    t0 = time.perf_counter()
    img = _renderer.render(P, size)
    mode = resolve_display(P)
    meta = {"display": mode, "scale_max": _renderer.last_scale if mode in (2, 3) else None,
            "log_scale": P["log_scale"], "size": size}
    if fmt == "png":
        import io
        from PIL import Image
        buf = io.BytesIO()
        Image.fromarray(img[..., :3].copy()).save(buf, format="PNG")
        data = buf.getvalue()
    else:
        data = _jpeg(img, quality)
    meta["render_ms"] = (time.perf_counter() - t0) * 1e3
    return meta, data


def job_probe(P: dict, size: int, x: int, y: int) -> dict:
    return _renderer.probe(P, size, x, y)


def job_plot(kind: str, P: dict, options: dict) -> str:
    """The plot's data, already as JSON text: the server sends the same text to every waiter."""
    import json
    from . import plots
    return json.dumps(plots.plot_data(kind, P, **options), separators=(",", ":"))


def job_lobe(P: dict, options: dict) -> tuple[bytes, list]:
    """The lobe image, and its pick points for the readout under the cursor."""
    from . import lobe
    return lobe.render_lobe(P, **options), lobe.last_pick()


TEXTURES = ("albedo", "roughness", "metalness", "normal", "height")


def job_textures(size: int) -> dict[str, bytes]:
    """Every map of the procedural brick wall at one size, as PNG bytes (the server keeps them in
    its byte-bounded cache). The generator's own caches are emptied afterwards: one 1024 px
    material is about 80 MB of float arrays, and this process must not keep one per size."""
    import io
    from PIL import Image
    from . import textures
    out = {}
    for name in TEXTURES:
        buf = io.BytesIO()
        Image.fromarray(textures.to_uint8(textures.generate(name, size))).save(buf, format="PNG")
        out[name] = buf.getvalue()
    for f in (getattr(textures, n, None) for n in ("_material", "_normal_map", "_bricks", "_grid")):
        if hasattr(f, "cache_clear"):
            f.cache_clear()
    return out


def job_pid() -> int:
    return os.getpid()


def job_sleep(seconds: float) -> int:
    """For tests of the deadline: a job that takes as long as asked."""
    time.sleep(seconds)
    return os.getpid()
